"""What ``[reference] spp = "auto"`` costs and keeps, on a suite: every scene's references rendered at
its fixed spp and with the auto rule (validation.mitsuba.auto_spp), at the scene's own size, no cache.

    python -m validation.perf.reference_spp scenes [--runs 3] [--times-only] [-o reference_spp.json]

Per scene: the truth's render time both ways (the median of ``runs`` renders, each with the cache off)
and the spp the auto rule reached; and the check the rule is made for, the agreement test of native
Phong shading (physical model, 8 x 8 samples) against step 3's reference (Mitsuba ``direct``, every
material the ``phong`` plugin, as the ladder's step 4), both ways: once with the scene's kd, once with
every material's kd (and the ka that defaults to it) 2 % higher on the native side: "caught" when
that fails the test, marked * where the scene's own kd fails it too (a scene whose native
approximations of light the test sees anyway). A scene whose
materials have no plain kd to scale (textures, spectra, conductors) has no kd check. The sums of the
truth's times, and of step 3's, close the table.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import phong
from phong import effects as phong_effects
from phong.scene import AUTO_SPP, Scene
from validation.ladder.divergence import opaque
from validation.measure import agreement
from validation.mitsuba.reference import render_reference
from validation.suite import collect, load_scene_file
from validation.timings import median

__all__ = ["scaled_kd", "scene_row", "main"]

KD = 1.02
K = 8


def scaled_kd(scene: Scene, factor: float = KD) -> Scene | None:
    """The scene with every plain-coloured kd (and a ka that defaults to it) times ``factor``; None
    when no material has one to scale."""
    mats, changed = [], False
    for m in scene.materials:
        plain = isinstance(m.diffuse, tuple) and m.diffuse_map is None and max(m.diffuse) > 0
        if plain and m.bsdf in ("phong", "diffuse", "roughplastic", "principled"):
            m = dataclasses.replace(m, diffuse=tuple(factor * c for c in m.diffuse))
            changed = True
        mats.append(m)
    return dataclasses.replace(scene, materials=tuple(mats)) if changed else None


def _timed(scene: Scene, spp, runs: int, **kw):
    refs = [render_reference(scene, spp=spp, cache=False, **kw) for _ in range(runs)]
    return refs[-1], median([r.seconds for r in refs])


def scene_row(scene: Scene, runs: int = 1, kd_check: bool = True) -> dict:
    """The scene's figures (module docstring); without the kd check when ``kd_check`` is false."""
    fixed = scene.reference.spp_or(1024)
    row = {"scene": scene.name, "size": [scene.camera.width, scene.camera.height],
           "fixed_spp": fixed}
    for how, spp in (("fixed", fixed), ("auto", AUTO_SPP)):
        ref, secs = _timed(scene, spp, runs, truth=True, spectral=scene.spectral)
        row[how] = {"spp": ref.spp, "seconds": secs, "precision": ref.precision}
    wrong = scaled_kd(scene) if kd_check else None
    if wrong is None or scene.spectral:
        row["kd_check"] = None
        return row
    frame = phong.render(wrong, shading="phong", model="physical", supersample=K, buffers=True)
    right = phong.render(scene, shading="phong", model="physical", supersample=K, buffers=True)
    row["kd_check"] = {}
    effects = phong_effects.infer(scene)
    drawable = opaque(scene, *[n for n in ("transmission", "subsurface") if getattr(effects, n)])  # step 3's scene
    for how, spp in (("fixed", fixed), ("auto", AUTO_SPP)):
        ref, secs = _timed(drawable, spp, runs, integrator="direct", materials="phong")
        a, ok = agreement.agreement_of(frame, ref), agreement.agreement_of(right, ref)
        row["kd_check"][how] = {"spp": ref.spp, "seconds": secs, "caught": not a.passed,
                                "fraction_passed": a.fraction_passed, "worst_z": a.worst_z,
                                "right_passes": ok.passed, "right_fraction_passed": ok.fraction_passed}
    return row


def _line(r: dict) -> str:
    kd = r["kd_check"]
    def word(k):
        return f"{'caught' if k['caught'] else 'missed'}{'' if k['right_passes'] else '*'}"
    caught = "-" if kd is None else f"{word(kd['fixed'])} / {word(kd['auto'])}"
    return (f"{r['scene']:<28} {r['fixed']['spp']:>6} {r['fixed']['seconds']:>8.2f} {r['auto']['spp']:>6} "
            f"{r['auto']['seconds']:>8.2f}   {caught}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m validation.perf.reference_spp", description=__doc__.splitlines()[0])
    p.add_argument("scenes", nargs="+")
    p.add_argument("--runs", type=int, default=1, help="renders per reference and way; the median time is kept")
    p.add_argument("--times-only", action="store_true", help="the truths' times only, no kd check")
    p.add_argument("-o", "--output", type=Path, help="write the rows as JSON here")
    args = p.parse_args(argv)
    rows = []
    print(f"{'scene':<28} {'fixed':>6} {'s':>8} {'auto':>6} {'s':>8}   2 % kd (fixed / auto; *: the right kd "
          f"fails too)")
    for f in collect(args.scenes):
        rows.append(scene_row(load_scene_file(f), args.runs, not args.times_only))
        print(_line(rows[-1]), flush=True)
        if args.output:                        # as it goes: a long run interrupted keeps its rows
            args.output.write_text(json.dumps({"rows": rows}, indent=1))
    total = {how: sum(r[how]["seconds"] for r in rows) for how in ("fixed", "auto")}
    checked = [r for r in rows if r["kd_check"]]
    step3 = {how: sum(r["kd_check"][how]["seconds"] for r in checked) for how in ("fixed", "auto")}
    lost = [r["scene"] for r in checked if r["kd_check"]["fixed"]["caught"] and not r["kd_check"]["auto"]["caught"]]
    print(f"truth references: fixed {total['fixed']:.1f} s, auto {total['auto']:.1f} s; step 3 references: fixed "
          f"{step3['fixed']:.1f} s, auto {step3['auto']:.1f} s; 2 % kd caught: fixed "
          f"{sum(r['kd_check']['fixed']['caught'] for r in checked)}, auto "
          f"{sum(r['kd_check']['auto']['caught'] for r in checked)} of {len(checked)}"
          f"{'; caught at fixed spp only: ' + ', '.join(lost) if lost else ''}")
    if args.output:
        args.output.write_text(json.dumps({"rows": rows, "truth_seconds": total, "step3_seconds": step3,
                                           "lost": lost}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
