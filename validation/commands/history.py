"""``phong-validate history A..B --history DB [--repo DIR] [--branch NAME] [...] RUN OPTIONS``: backfill
a history. Every first-parent commit of the range (oldest first; one commit alone is a range of one)
is checked out in a temporary git worktree, gets an environment (made once per distinct set of
dependencies and reused), and runs ``phong-validate run RUN OPTIONS`` with its own code, recorded
with ``--commit SHA --branch NAME`` (validation.history.backfill). Commits already recorded for this
machine are skipped; a commit that fails to install or run is recorded as failed (a gap on the
dashboard) and the backfill goes on. Ctrl-C stops it: what was recorded stays.

With ``--workers N`` or ``--cluster ADDRESS`` the commits run as Dask tasks, N at a time on a
LocalCluster or on the scheduler's workers, and this process records each as it finishes
(validation.cluster.backfill).

``--history`` may be left out where PHONG_VALIDATE_HISTORY holds the history; each commit's run
gets it through its environment, never on its command line.

RUN OPTIONS are what ``phong-validate run`` takes, scenes included (relative paths are the commit's
own files: each run starts in its worktree), except -o / --history / --commit / --branch: Mitsuba
XML scenes too, with ``-D KEY=VALUE`` (repeatable) and ``--skip-unsupported`` as ``run`` takes them
(a malformed ``-D`` exits 2 before any commit is checked out; a commit whose code cannot read XML
fails, a gap, as any run that fails).

Exit status: 0 every commit recorded or skipped; 1 some commit failed (recorded as a gap); 2 bad
input (an unknown range, a reserved run option, an unusable database); 130 interrupted.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from validation.commands.args import add_cluster
from validation.history.settings import ENV_MODES, RESERVED_OPTIONS


def _own_options(parser) -> None:
    parser.add_argument("--history", metavar="DB", help="the run history (an SQLite path or an SQLAlchemy URL; "
                                                        "default: $PHONG_VALIDATE_HISTORY)")
    parser.add_argument("--repo", metavar="DIR", help="the git repository (default: the current folder's)")
    parser.add_argument("--branch", metavar="NAME",
                        help="the branch recorded with each run (default: B of A..B when it names a branch)")
    parser.add_argument("--env-dir", metavar="DIR",
                        help="where the environments are kept and reused (default: $PHONG_CACHE/history-envs)")
    parser.add_argument("--environment", choices=ENV_MODES, default="shared",
                        help="shared (default): environments see this one's packages and install only the "
                             "dependencies a commit changed; isolated: each installs all of its own")
    parser.add_argument("--retry-failed", action="store_true", help="run commits recorded as failed again")
    parser.add_argument("--logs", metavar="DIR", help="keep each commit's install and run output in DIR/<sha>.log")
    parser.add_argument("--timeout", type=float, metavar="S", help="stop a commit's run after S seconds (a failure)")
    add_cluster(parser, "commit")


def add_arguments(parser) -> None:
    parser.add_argument("range", metavar="A..B", help="the commits: the first-parent line from A (excluded) to B")
    _own_options(parser)
    parser.add_argument("run_options", nargs=argparse.REMAINDER, metavar="RUN OPTIONS",
                        help="options and scenes of phong-validate run")


def _split(args) -> tuple[argparse.Namespace, list[str]]:
    """History's own options wherever they stand (before or among the run options), and the rest."""
    p = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
    _own_options(p)
    own, rest = p.parse_known_args(args.run_options)
    defaults = vars(p.parse_args([]))
    for k, v in vars(own).items():
        if v != defaults[k]:              # given among the run options: it wins
            setattr(args, k, v)
    return args, rest


def _check_defines(run_options: list[str]) -> None:
    """CliError (exit 2) for a malformed ``-D KEY=VALUE`` among the run options, before any commit
    is checked out (the scenes themselves are each commit's own files, read there)."""
    from phong.inputs import parse_define
    from validation.errors import CliError
    for i, o in enumerate(run_options):
        if o in ("-D", "--define"):
            text = run_options[i + 1] if i + 1 < len(run_options) else ""
        elif o.startswith("--define="):
            text = o.split("=", 1)[1]
        elif o.startswith("-D"):
            text = o[2:]
        else:
            continue
        try:
            parse_define(text)
        except ValueError as e:
            raise CliError(f"history: -D: {e}") from None


def command(args) -> int:
    from validation.builds.build import remove_leftovers
    from validation.builds.git import is_work_tree
    from validation.errors import CliError
    from validation.history.backfill import CommitRun, backfill
    from validation.history.commits import branch_of_range, commits_of_range
    from validation.history.database import history_target, open_history
    from validation.masking import masked
    args, run_options = _split(args)
    history = given = history_target(args.history)
    if not history:
        raise CliError("history: --history DB is required (or set PHONG_VALIDATE_HISTORY)")
    if not run_options:
        raise CliError("history: give the scenes to run, and any other option of phong-validate run "
                       "(e.g. history A..B --history DB scenes --timing-runs 10)")
    bad = [o for o in run_options if o.split("=", 1)[0] in RESERVED_OPTIONS]
    if bad:
        raise CliError(f"history: {bad[0]} is set by the backfill itself (each commit's report is temporary; "
                       f"--commit and --branch name the commit)")
    _check_defines(run_options)
    repo = Path(args.repo or ".").absolute()
    if not is_work_tree(repo):
        raise CliError(f"--repo {repo}: not a git work tree")
    commits = commits_of_range(args.range, repo)
    branch = args.branch if args.branch is not None else branch_of_range(args.range, repo)
    if "://" not in history:
        history = str(Path(history).absolute())
    open_history(history).close()                     # an unusable database exits 2 before any work
    work = CommitRun(repo=str(repo), history=history, run_options=run_options, branch=branch,
                     env_dir=args.env_dir, env_mode=args.environment, retry_failed=args.retry_failed,
                     timeout_s=args.timeout, logs=args.logs)
    print(f"history: {len(commits)} commit(s) of {args.range} in {repo}, recorded into {masked(given)}"
          f"{f' as branch {branch}' if branch else ''}", flush=True)
    from validation.cluster.client import connect
    pool = connect(args.workers, args.cluster, args.cache, tls=args.tls)
    if pool is None:
        from validation.store import using_cache
        with using_cache(args.cache):
            result = backfill(commits, work)
    else:
        from validation.cluster.backfill import backfill_on
        with pool:
            result = backfill_on(pool, commits, work)
        if result.interrupted:          # the workers are gone now: what the killed ones left behind
            done = {o.commit for o in result.outcomes}
            remove_leftovers(repo, [c for c in commits if c not in done])
    print(f"history: {result.count('recorded')} recorded, {result.count('failed')} failed (recorded as gaps), "
          f"{result.count('skipped')} skipped, of {result.total}"
          + (f"; interrupted after {len(result.outcomes)}: what was recorded stays" if result.interrupted else ""))
    if result.interrupted:
        return 130
    return 1 if result.count("failed") else 0
