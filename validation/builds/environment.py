"""A build's virtual environment: one per distinct set of dependencies, made once and reused.

    python, how = environment(tree, env_dir, "shared", log)   # how: "reused", "made", "made, 2 dependencies installed"

The set is ``[project] dependencies`` and ``requires-python`` of the commit's pyproject.toml; its
environment lives under ``env_dir`` and serves every commit with the same set, as ``asv run A..B``
does. ``shared`` (the default): the environment sees the packages of the process that makes it (a
.pth file naming its site-packages), so a commit whose dependencies are this checkout's installs
nothing; where they differ, ``pip install`` puts that commit's dependencies into its environment,
ahead of the shared ones (that needs the package index). ``isolated`` shares nothing: every
environment installs all of its dependencies. The commit's own code is never installed: a build
runs in its worktree, whose packages come first.

Two processes that need one environment at once take turns (a lock file beside it): the second
finds it made. One that cannot be made raises BuildError, the half-made folder removed.
"""
from __future__ import annotations

import fcntl
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tomllib
from pathlib import Path

from validation.digests import json_digest
from validation.errors import BuildError
from validation.masking import masked

__all__ = ["environment", "dependencies", "ENV_MODES"]

#: a build's environment: one per dependency set that sees this one's packages, or its own
ENV_MODES = ("shared", "isolated")


def dependencies(pyproject: Path) -> dict:
    """{"requires_python", "dependencies"} of a pyproject.toml (BuildError when unreadable)."""
    try:
        doc = tomllib.loads(pyproject.read_text())
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise BuildError(f"{pyproject.name}: cannot read it ({e})") from None
    project = doc.get("project") or {}
    deps = project.get("dependencies") or []
    if not isinstance(deps, list) or not all(isinstance(d, str) for d in deps):
        raise BuildError(f"{pyproject.name}: [project] dependencies is not a list of strings")
    return {"requires_python": project.get("requires-python"), "dependencies": sorted(deps)}


def _own_dependencies() -> dict | None:
    """The dependencies of the checkout this code runs from (its pyproject.toml), if it has one."""
    here = Path(__file__).resolve().parents[2] / "pyproject.toml"
    try:
        return dependencies(here) if here.is_file() else None
    except BuildError:
        return None


def _site_packages() -> list[str]:
    """The running environment's site-packages folders (shared with the builds' environments)."""
    paths = [sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]]
    return list(dict.fromkeys(p for p in paths if os.path.isdir(p)))


def _pip(env: Path, args: list[str], log) -> None:
    cmd = [sys.executable, "-m", "pip", "--python", str(env / "bin" / "python"), "--disable-pip-version-check",
           "install", "-q", *args]
    p = subprocess.run(cmd, capture_output=True, text=True)
    log.write(masked(f"$ {' '.join(cmd)}\n{p.stdout}{p.stderr}\n"))
    if p.returncode != 0:
        last = next((ln for ln in reversed((p.stderr or p.stdout).splitlines()) if ln.strip()), "")
        raise BuildError(f"pip install exited {p.returncode}: {last.strip()}")


def environment(worktree: Path, env_dir: Path, mode: str = "shared", log=None) -> tuple[Path, str]:
    """(the environment's python, how it was got: "reused" | "made" | "made, N dependencies
    installed") for the commit checked out in ``worktree`` (module docstring); BuildError when
    it cannot be made (the half-made one is removed)."""
    if mode not in ENV_MODES:
        raise ValueError(f"mode: expected one of {ENV_MODES}, got {mode!r}")
    deps = dependencies(worktree / "pyproject.toml")
    py = f"{sys.version_info.major}.{sys.version_info.minor}"
    own = _own_dependencies() if mode == "shared" else None
    install = [] if own is not None and own["dependencies"] == deps["dependencies"] else deps["dependencies"]
    key = json_digest([mode, py, sys.prefix if mode == "shared" else "", install])[:16]
    env = env_dir / f"{mode}-py{py}-{key}"
    python = env / "bin" / "python"
    env_dir.mkdir(parents=True, exist_ok=True)
    log = log or open(os.devnull, "w")  # noqa: SIM115 - closed with the process; a sink when no log is kept
    with open(env_dir / f"{env.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)               # two builds (or workers) make one environment once
        if (env / ".ready").is_file():
            return python, "reused"
        shutil.rmtree(env, ignore_errors=True)
        try:
            subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(env)], check=True,
                           capture_output=True, text=True)
            site = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                       check=True, capture_output=True, text=True).stdout.strip())
            if mode == "shared":
                (site / "_phong_validate_shared.pth").write_text("".join(f"{p}\n" for p in _site_packages()))
            if install:
                _pip(env, install, log)
        except (OSError, subprocess.CalledProcessError, BuildError) as e:
            shutil.rmtree(env, ignore_errors=True)
            why = e.stderr.strip().splitlines()[-1] if isinstance(e, subprocess.CalledProcessError) and e.stderr \
                else str(e)
            raise BuildError(f"cannot make the environment: {why}") from None
        (env / ".ready").write_text(json.dumps({"mode": mode, "python": py, "installed": install}, indent=1))
    return python, "made" + (f", {len(install)} dependencies installed" if install else "")
