"""``phong-validate dashboard --history DB -o SITE [--repo DIR] [--ref REF] [--images N]``: the
regression dashboard, a static site of every series of the history with its change points
(validation.history.dashboard). It opens from disk: no server, no network.

Exit status: 0 written; 2 bad input or environment (an unusable database, an unwritable SITE: one
line on stderr, nothing half-written).
"""
from __future__ import annotations

from pathlib import Path

from validation.commands.args import non_negative_int


def add_arguments(parser) -> None:
    parser.add_argument("--history", metavar="DB",
                        help="the run history: an SQLite path or an SQLAlchemy URL (default: $PHONG_VALIDATE_HISTORY)")
    parser.add_argument("-o", "--output", default="reports/dashboard", metavar="SITE",
                        help="the site's folder (default reports/dashboard)")
    parser.add_argument("--repo", metavar="DIR", help="the git repository whose commit graph orders the runs "
                                                      "(default: the code's)")
    parser.add_argument("--ref", metavar="REF", help="the first-parent line of runs without a branch of the "
                                                     "repository (default HEAD)")
    parser.add_argument("--images", type=non_negative_int, default=100, metavar="N",
                        help="previews for the newest N runs of each machine and branch (default 100; 0: none)")


def command(args) -> int:
    from validation.errors import CliError
    from validation.history.dashboard import build, write_site
    from validation.history.database import history_target, open_history
    from validation.store import check_writable
    target = history_target(args.history)
    if not target:
        raise CliError("dashboard: --history DB is required (or set PHONG_VALIDATE_HISTORY)")
    out = Path(args.output)
    check_writable(out, folder=True)
    repo = Path(args.repo) if args.repo else None
    history = open_history(target)
    try:
        doc = build(history, repo, args.ref)
        write_site(doc, history, out, images=args.images)
    finally:
        history.close()
    worse = sum(1 for c in doc["change_points"] if c["direction"] == "worse")
    print(f"dashboard: {len(doc['series'])} series of {len(doc['runs'])} runs, {len(doc['change_points'])} change "
          f"point(s) ({worse} worse); {out / 'index.html'}")
    for c in doc["change_points"]:
        print(f"  {c['direction']:6s} {c['scene']}: {c['measure']} at {(c['commit'] or '?')[:10]} (run {c['run']}): "
              f"{c['before']:.4g} -> {c['after']:.4g} ({c['sigmas']:+.1f} sigma)")
    return 0
