"""Builds: a commit of a repository checked out and made runnable, to run its own code.

    git.py          running git: the one way the harness calls it (the code's repository by default)
    worktree.py     a commit checked out into a git worktree of its own, removed whatever happens
    environment.py  a virtual environment per distinct set of dependencies, made once and reused
    build.py        the three together: ``with checked_out(repo, sha, env_dir) as b: b.run([...])``

The history's backfill (validation.history.backfill) and the cluster's (validation.cluster.backfill)
run each commit of a range as a build; two builds can stand side by side (each has its own
worktree and folder). This package depends only on validation.errors and validation.masking.
"""
