"""``phong-validate accept SCENE... --run ID|REF [--measure M] --note TEXT [--history DB]``: mark a
change as intended (validation.history.accept). The run becomes the new baseline of the scene's
series: the dashboard's change detection restarts there and shows the note, and ``compare`` judges
the covered measures against it.

Exit status: 0 recorded; 2 bad input (a run the history does not have, a scene it did not run, a
measure it does not hold, an empty note: one line on stderr, nothing recorded).
"""
from __future__ import annotations


def add_arguments(parser) -> None:
    parser.add_argument("scenes", nargs="+", metavar="SCENE", help="the scenes (as the run named them)")
    parser.add_argument("--run", required=True, metavar="ID|REF",
                        help="the run to accept: a run id of the history, or a git ref / commit / branch "
                             "(its newest run)")
    parser.add_argument("--measure", metavar="M",
                        help="only this measure: a family (noise_free, agreement, timing), or a measure or its "
                             "prefix as the dashboard names them (noise_free/native_phong, timing/native_flat); "
                             "default: every measure of the scene")
    parser.add_argument("--note", required=True, metavar="TEXT", help="why the change is intended")
    parser.add_argument("--history", metavar="DB",
                        help="the run history (default: $PHONG_VALIDATE_HISTORY, else reports/history.sqlite)")


def command(args) -> int:
    from validation.history.accept import accept
    from validation.history.database import history_target, open_history
    history = open_history(history_target(args.history, "reports/history.sqlite"))
    try:
        rows = accept(history, list(dict.fromkeys(args.scenes)), args.run, args.note, args.measure)
    finally:
        history.close()
    for a in rows:
        by = f"{a.who} <{a.email}>" if a.email else a.who
        print(f"accepted: {a.scene} {a.measure or '(every measure)'} at run {a.run} "
              f"({(a.commit or 'no commit')[:12]}) by {by}, {a.created}: {a.note}")
    return 0
