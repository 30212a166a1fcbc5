"""The ladder's Mitsuba rungs of a scene read from Mitsuba 3 XML: the file itself, with only what the
rung changes changed.

A rung is asked for as for any scene (validation.mitsuba.reference.render_reference): the scene the
rung renders, which is the file's translation with the rung's changes (``dataclasses.replace`` of
the loaded scene: ``[effects] transmission`` / ``subsurface`` off, materials replaced by their
fitted ``phong`` lobes, the lights removed), an integrator and a materials mode. Here the rung is
made of Mitsuba's own parse of the file (validation.mitsuba.xml_scene.parse), node by node, against
the file's own translation (validation.mitsuba.xml_truth.Truth.translation):

- integrator ``direct``: the file's own when it is ``direct`` (``moment`` / ``aov`` unwrapped), else
  ``direct`` with the file's ``hide_emitters``; ``path`` / ``volpath`` likewise, with ``max_depth``
  when given; none: the file's own;
- a shape's BSDF, where the rung's Mitsuba BSDF of the shape's material is not the translation's
  (validation.mitsuba.scene.bsdf_spec: materials "phong" gives the ``phong`` plugin with
  phong.materials.phong_params' kd, ks, alpha; a dielectric whose effect is off its opaque
  stand-in; a fitted material its ``phong`` lobe): that BSDF, inside copies of the file's
  ``twosided``, ``mask``, ``bumpmap`` and ``normalmap`` wrappers (they are not the BRDF model);
- the shape's ``interior`` medium removed where its material is drawn as its opaque stand-in;
- no lights in the rung's scene while the translation has some (the ambient row): every emitter but
  ``constant`` and ``envmap`` removed, the area emitters of shapes too (the shapes stay, as the
  file has them);
- ``width`` / ``height`` given: the film's size.

Sensor, film, reconstruction filter, sampler, shapes and their transforms, textures, media and
emitters are the file's. A change of the rung's scene that the file has no place for (another
camera, some of the lights changed) is a MitsubaSceneError.
"""
from __future__ import annotations

import mitsuba as mi

from phong import effects as phong_effects
from phong.scene import Scene
from validation.errors import MitsubaSceneError
from validation.mitsuba import scene as mitsuba_scene
from validation.mitsuba import xml_scene, xml_truth

__all__ = ["Rung", "derive", "ENVIRONMENT", "KEPT_WRAPPERS", "step4_approximations"]

#: the emitters that stay when a rung removes the lights: the environment
ENVIRONMENT = ("constant", "envmap")
#: the BSDF wrappers the translation names (the native side has none) that every Mitsuba rung keeps
KEPT_WRAPPERS = tuple(w for w in xml_scene.WRAPPERS if w != "twosided")

_REF = mi.Properties.Type.ResolvedReference


class Rung:
    """A rung of an XML scene: the changed parse (``state``), the integrator dict (``integrator``)
    and what was changed (``changes``, JSON-able: the rung's part of the cache key)."""

    def __init__(self, state, integrator: dict, changes: dict):
        self.state, self.integrator, self.changes = state, integrator, changes


def _kind(state, index: int) -> str:
    return str(state.nodes[index].type).rsplit(".", 1)[-1]


def _refs(state, index: int, kind: str) -> list[tuple[str, int]]:
    """(key, node index) of each reference of node ``index`` to a node of ``kind`` (BSDF, Emitter, ...)."""
    p = state.nodes[index].props
    return [(k, p[k].index()) for k in p.keys() if p.type(k) == _REF and _kind(state, p[k].index()) == kind]


def _set(state, index: int, key: str, value=None):
    """Property ``key`` of node ``index`` set to ``value`` (None: removed)."""
    node = state.nodes[index]
    p = node.props
    if key in p:
        del p[key]
    if value is not None:
        p[key] = value
    node.props = p


def _append(state, like: int, props) -> int:
    """A new node of the type and place of node ``like`` with ``props``; its index."""
    node = mi.parser.SceneNode()
    old = state.nodes[like]
    node.type, node.file_index, node.offset, node.props = old.type, old.file_index, old.offset, props
    state.nodes.append(node)
    return len(state.nodes) - 1


def integrator(file: dict, name: str | None, max_depth: int | None) -> dict:
    """The rung's integrator dict from the file's (xml_truth.integrator_dict) and the rung's name."""
    if name in (None, "auto", file["type"]) and max_depth is None:
        return dict(file)
    if name in (None, "auto"):
        name = file["type"]
    out = {"type": name}
    if "hide_emitters" in file:
        out["hide_emitters"] = bool(file["hide_emitters"])
    if name != "direct":
        depth = max_depth if max_depth is not None else file.get("max_depth")
        if depth is not None:
            out["max_depth"] = int(depth)
    return out


def _bsdf_chain(state, shape: int) -> list[tuple[int, str]] | None:
    """[(node, key of the BSDF inside it)] from the shape through the wrappers to the BSDF the
    translation takes its coefficients from (the last key names it); None: the shape has none."""
    chain, node = [], shape
    while True:
        refs = _refs(state, node, "BSDF")
        if not refs:
            return chain or None
        key, inner = refs[0]
        chain.append((node, key))
        if state.nodes[inner].props.plugin_name() not in xml_scene.WRAPPERS:
            return chain
        node = inner


def _replace_bsdf(state, chain: list[tuple[int, str]], bsdf: dict):
    """The BSDF at the chain's end replaced by ``bsdf`` (a bsdf_spec dict), the wrappers between the
    shape and it copied (another shape may hold the originals)."""
    value = mi.load_dict(mitsuba_scene.build(bsdf))
    for node, key in reversed(chain[1:]):
        props = mi.Properties(state.nodes[node].props)
        if key in props:
            del props[key]
        props[key] = value
        value = mi.Properties.ResolvedReference(_append(state, node, props))
    shape, key = chain[0]
    _set(state, shape, key, value)


def _spec(scene: Scene, effects: phong_effects.Effects, name: str, materials: str) -> dict:
    return mitsuba_scene.bsdf_spec(scene.material(name), materials, effects.specular, effects)


def _check(scene: Scene, translation: Scene) -> bool:
    """Whether the rung removes the lights; MitsubaSceneError for a change the file has no place for."""
    if scene.camera != translation.camera:
        raise MitsubaSceneError(f"{scene.name}: a rung of a Mitsuba XML scene keeps the file's sensor (the rung's "
                                f"camera is not the file's)")
    if scene.ambient != translation.ambient:
        raise MitsubaSceneError(f"{scene.name}: a rung of a Mitsuba XML scene keeps the file's environment")
    if scene.lights == translation.lights:
        return False
    if not scene.lights:
        return True
    raise MitsubaSceneError(f"{scene.name}: a rung of a Mitsuba XML scene keeps the file's lights, or removes them "
                            f"all (the environment stays)")


def derive(truth: xml_truth.Truth, scene: Scene, integrator_name: str | None = None, max_depth: int | None = None,
           materials: str = "scene", width: int | None = None, height: int | None = None) -> Rung:
    """The rung of ``truth``'s file that ``scene`` and the arguments ask for (module docstring)."""
    translation = truth.translation()
    no_lights = _check(scene, translation)
    state = mi.parser.ParserState(truth.state)
    name = xml_scene.namer(truth.file, state)
    changes: dict = {}
    rung_materials = {o.name: o.material for o in scene.objects}
    file_materials = {o.name: o.material for o in translation.objects}
    rung_effects, file_effects = phong_effects.infer(scene), phong_effects.infer(translation)
    for i in range(len(state.nodes)):
        if _kind(state, i) != "Shape" or state.nodes[i].props.plugin_name() in ("shapegroup", "instance"):
            continue
        element = name(i)
        if no_lights:
            for key, e in _refs(state, i, "Emitter"):
                _set(state, i, key)
                changes.setdefault("emitters removed", []).append(name(e))
        if element not in rung_materials or element not in file_materials:
            continue        # an emitting shape, or one the native side leaves out: the file's
        m = rung_materials[element]
        want = _spec(scene, rung_effects, m, materials)
        have = _spec(translation, file_effects, file_materials[element], "scene")
        if want != have:
            chain = _bsdf_chain(state, i)
            if chain is not None:
                _replace_bsdf(state, chain, want)
                changes.setdefault("bsdf", {})[element] = want
        if translation.material(file_materials[element]).interior is not None \
                and not mitsuba_scene.simulated(scene.material(m), rung_effects):
            for key, _ in _refs(state, i, "Medium"):
                if key == "interior":
                    _set(state, i, key)
                    changes.setdefault("interior removed", []).append(element)
    if no_lights:
        for key, e in _refs(state, 0, "Emitter"):
            if state.nodes[e].props.plugin_name() not in ENVIRONMENT:
                _set(state, 0, key)
                changes.setdefault("emitters removed", []).append(name(e))
    if width is not None or height is not None:
        _film_size(state, width, height)
        changes["size"] = [width, height]
    integ = integrator(truth.integrator, integrator_name, max_depth)
    if integ != truth.integrator:
        changes["integrator"] = {k: str(v) for k, v in integ.items()}
    return Rung(state, integ, changes)


def step4_approximations(scene: Scene) -> list[str]:
    """The approximations of a translated scene that lie between step 3 (the file, its BSDFs as the
    ``phong`` plugin with the translated coefficients) and native shading, as "element: what the
    native side does": all but those of a BSDF or its texture (step 3 draws the translation's
    coefficients already; not a wrapper it keeps, nor one left out) and of the integrator (step 3
    renders direct light whatever the file's)."""
    out = []
    for a in scene.approximations:
        element = a.object.split(" (")[0]
        tag = element.split("[")[0]
        if tag == "integrator" or (tag in ("bsdf", "texture") and a.native != "left out"
                                   and a.plugin not in KEPT_WRAPPERS):
            continue
        out.append(f"{element}: {a.native}")
    return out


def _film_size(state, width: int | None, height: int | None):
    for i in range(len(state.nodes)):
        if _kind(state, i) == "Film":
            for key, v in (("width", width), ("height", height)):
                if v is not None:
                    _set(state, i, key, int(v))
