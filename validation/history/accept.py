"""Triage: a change marked as intended, so that it stops being reported.

    accept(history, ["tiny-glossy"], "42", note="kd of the red plastic raised on purpose")
    accepted(history)        # every acceptance, oldest first, with its run's commit, branch and time

``phong-validate accept SCENE... --run ID|REF [--measure M] --note TEXT`` records, per scene, the run
that is the new baseline of its series (a "new positive", as Skia Gold calls one; a distribution
change, as conbench does), the measure it is accepted for (None: every measure of the scene; a
family, ``noise_free``, ``agreement``, ``timing``; or a measure or its prefix, ``timing/native_phong``,
``noise_free/native_flat``), the note, who (git's user.name and user.email, else the OS user) and
when (UTC).

What it changes:

* the dashboard's change detection cuts each series it covers at that commit: the series restarts
  there, no change point is reported across it, and the chart shows the note at the cut;
* ``compare BASE NEW`` judges the scene's covered measures against the accepted run instead of BASE
  where the accepted run lies between them (newer than BASE, not newer than NEW, or NEW's commit):
  the intended change is not a regression. Compare's measures map to the dashboard's names as
  noise_free/RUNG, timing/RENDER/PASS; the scene's verdict and agreement checks are rebased by an
  acceptance of the whole scene or of ``agreement``.
"""
from __future__ import annotations

import dataclasses
import getpass
from dataclasses import dataclass
from pathlib import Path

import sqlalchemy as sa

from validation.builds.git import git
from validation.clock import utc_now
from validation.errors import HistoryError
from validation.history import schema
from validation.history.compare import Comparison, compare
from validation.history.record import Run, load_run
from validation.history.refs import resolve
from validation.history.series import FAMILIES

__all__ = ["Acceptance", "accept", "accepted", "run_measures", "covers", "who", "finding_measure", "rebase"]


@dataclass(frozen=True)
class Acceptance:
    id: int
    run: int
    scene: str
    measure: str | None
    note: str
    who: str
    email: str | None
    created: str
    commit: str | None          # the accepted run's
    branch: str | None
    run_created: str
    machine: str

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def covers(pattern: str | None, measure: str) -> bool:
    """Whether an acceptance for ``pattern`` covers ``measure`` (None covers every measure; a
    family or prefix covers the measures below it)."""
    return pattern is None or measure == pattern or measure.startswith(pattern + "/")


def run_measures(run: Run, scene: str) -> set[str]:
    """The dashboard's measures that a run holds for a scene (validation.history.series)."""
    s = run.scenes[scene]
    out = set()
    for g in s.rungs.values():
        r = s.renders.get(g.render)
        if r is not None and r.side == "native" and g.against == "truth":
            out |= {f"noise_free/{g.id}", f"agreement/{g.id}"}
    for rid, r in s.renders.items():
        if r.side == "native":
            out |= {f"timing/{rid}/{p}" for p in r.samples}
    return out


def finding_measure(f) -> str | None:
    """The dashboard's measure of a compare finding (None: a scene-wide one: verdict, checks ...)."""
    if f.measure == "noise_free":
        return f"noise_free/{f.subject}"
    if f.measure == "timing":
        return "timing/" + "/".join(f.subject.split())
    if f.measure in ("check", "verdict"):
        return "agreement"
    return None


def who() -> tuple[str, str | None]:
    """(name, email): git's user.name and user.email, else the OS user and no email."""
    name = git(["config", "user.name"])
    email = git(["config", "user.email"])
    if not name:
        try:
            name = getpass.getuser()
        except (KeyError, OSError):
            name = "unknown"
    return name, email or None


def _check_measure(measure: str, have: set[str], scene: str, run: Run) -> None:
    if measure in FAMILIES or any(covers(measure, m) for m in have):
        return
    families = sorted({m.rsplit("/", 1)[0] for m in have if m.count("/") == 2} | {m for m in have
                                                                                   if m.count("/") == 1})
    raise HistoryError(f"--measure {measure}: no such measure of {scene} in {run.where} (its measures: "
                       f"{', '.join(FAMILIES)}, or one of {', '.join(families[:12])}"
                       f"{', ...' if len(families) > 12 else ''})")


def accept(history, scenes: list[str], run_name: str, note: str, measure: str | None = None) -> list[Acceptance]:
    """Record the acceptances (module docstring); HistoryError (exit status 2) for a run the
    history does not have, a scene it did not run, a measure it does not hold, an empty note."""
    if not note.strip():
        raise HistoryError("--note: say why the change is intended (an empty note)")
    if run_name and Path(run_name).is_dir():
        raise HistoryError(f"--run {run_name}: a report folder; accept needs a run of the history (an id or a ref)")
    try:
        run = resolve(run_name, history)
    except HistoryError as e:
        raise HistoryError(f"--run {e}") from None
    if run.id is None:
        raise HistoryError(f"--run {run_name}: not a run of {history.where}")
    for scene in scenes:
        if scene not in run.scenes:
            raise HistoryError(f"{scene}: not a scene of {run.where} (it ran {', '.join(sorted(run.scenes))})")
        if measure is not None:
            _check_measure(measure, run_measures(run, scene), scene, run)
    name, email = who()
    now = utc_now()
    with history.transaction() as conn:
        for scene in scenes:
            conn.execute(sa.insert(schema.accepted).values(run_id=run.id, scene=scene, measure=measure,
                                                           note=note.strip(), who=name, email=email, created=now))
    return [a for a in accepted(history) if a.run == run.id and a.created == now and a.scene in scenes]


def accepted(history) -> list[Acceptance]:
    """Every acceptance, oldest first, with its run's commit, branch, time and machine."""
    a, r = schema.accepted, schema.runs
    with history.transaction() as conn:
        rows = conn.execute(sa.select(a.c.id, a.c.run_id, a.c.scene, a.c.measure, a.c.note, a.c.who, a.c.email,
                                      a.c.created, r.c.commit_sha, r.c.branch, r.c.created, r.c.machine_key)
                            .join(r, a.c.run_id == r.c.id).order_by(a.c.id)).all()
    return [Acceptance(*row) for row in rows]


# --------------------------------------------------------------------------- compare against the accepted run

def _applies(a: Acceptance, base: Run, new: Run) -> bool:
    """Whether the accepted run lies between BASE and NEW: not BASE, and NEW itself, NEW's commit,
    or newer than BASE and not newer than NEW."""
    if a.run == base.id:
        return False
    if a.run == new.id or (new.commit and a.commit == new.commit):
        return True
    return bool(base.created) and bool(new.created) and base.created < a.run_created <= new.created


def _only(run: Run, scene: str) -> Run:
    return dataclasses.replace(run, scenes={scene: run.scenes[scene]})


def _covered(pattern: str | None, f) -> bool:
    if pattern is None:
        return True
    m = finding_measure(f)
    return m is not None and covers(pattern, m)


def rebase(result: Comparison, history, **compare_kw) -> Comparison:
    """``result`` with each accepted (scene, measure) judged against its accepted run instead of
    BASE, where that run lies between BASE and NEW (module docstring); the newest acceptance of a
    scene and measure wins. A note says what was rebased."""
    base, new = result.base, result.new
    newest: dict[tuple, Acceptance] = {}
    for a in accepted(history):
        if a.scene in new.scenes and _applies(a, base, new):
            newest[(a.scene, a.measure)] = a
    if not newest:
        return result
    findings, notes, runs = list(result.findings), list(result.notes), {}
    for (scene, pattern), a in sorted(newest.items(), key=lambda kv: kv[1].id):
        if a.run not in runs:
            runs[a.run] = load_run(history, a.run)
        if scene not in runs[a.run].scenes:
            continue
        sub = compare(_only(runs[a.run], scene), _only(new, scene), **compare_kw)
        against = f"against run {a.run} (accepted by {a.who} on {a.created[:10]}: {a.note})"
        kept = [f for f in findings if not (f.scene == scene and _covered(pattern, f))]
        moved = [dataclasses.replace(f, note=f"{f.note}; {against}" if f.note else against)
                 for f in sub.findings if _covered(pattern, f)]
        findings = kept + moved
        notes.append(f"{scene}: {pattern or 'every measure'} judged {against}")
    return dataclasses.replace(result, findings=findings, notes=notes)
