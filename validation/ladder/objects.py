"""Per object of a translated scene (a Mitsuba XML file): the native verdict over the object's own
pixels, with the approximations that name the object or its material.

For object i, the pixels whose native object buffer is i (silhouettes excluded, as in the scene's
agreement test) are tested by the agreement z-test (validation.measure.agreement) of native Phong
shading (step 4, ``native_phong``) against the truth, and also against step 3 (Mitsuba with the
object's material as the ``phong`` plugin: what native shading must reproduce within noise). A
verdict is "untested" where the object covers no pixel of its own.
"""
from __future__ import annotations

import numpy as np

from validation.measure.agreement import agreement

__all__ = ["object_verdicts"]


def _related(scene, obj) -> list[dict]:
    """The approximations of the object's element or of its material's element (named alike)."""
    own = obj.name
    material = obj.material
    out = []
    for a in scene.approximations:
        element = a.object.split(" (")[0]
        if a.object == own or element == material or element == material.split("+")[0]:
            out.append(a.as_dict())
    return out


def object_verdicts(lad) -> list[dict]:
    """[{object, material, bsdf, pixels, vs_truth: {verdict, fraction_passed}, vs_phong_brdf: {...},
    approximations}] of ``lad`` (a validation.ladder.divergence.Ladder), one per object."""
    scene, renders, buffers = lad.scene, lad.renders, lad.buffers
    native, truth, p3 = renders["native_phong"], renders["truth"], renders["phong_brdf"]
    ids = np.asarray(buffers["object"])
    out = []
    for i, obj in enumerate(scene.objects):
        mask = ids == i
        entry = {"object": obj.name or f"object[{i}]", "material": obj.material,
                 "bsdf": scene.material(obj.material).bsdf, "pixels": int(mask.sum())}
        for key, ref in (("vs_truth", truth), ("vs_phong_brdf", p3)):
            a = agreement(native.image, ref.image, ref.stderr, buffers=buffers, mask=mask)
            entry[key] = {"verdict": a.verdict, "fraction_passed": float(a.fraction_passed),
                          "pixels_tested": int(a.pixels_tested)}
        entry["approximations"] = _related(scene, obj)
        out.append(entry)
    return out
