"""The build plan: a DAG of steps holding only what the scene needs, each with its ``why``.

Rules (docs/scene.md):

* a normal map (``textures/<m>_normal.png``) only for techniques that shade with
  one (normal and the parallax family), and only when the material does not
  bring its own (``normal = "..."`` is used as it is);
* a packed normal + depth texture (``textures/<m>_packed.png``) only for the
  parallax techniques;
* a cone map (``textures/<m>_cone.png``) only for a material with ``cone = "conservative" | "relaxed"``,
  baked from its height (or depth) map as ``bumptool cone`` bakes it; the preview steps by it when it
  renders the cone technique of that mode (the other cone technique's map is baked on the fly);
* previews (``previews/<m>/<technique>.png``) only for the technique in use,
  every technique the material's inputs allow with ``previews = "all"``, none
  with ``"none"``;
* a glTF (``meshes/<mesh>.glb``) per mesh; inside it an unwrap only when a
  textured material sits on a mesh without UVs, and tangents only when the
  material has a normal map and the mesh lacks good tangents (its own good
  ones are kept);
* a bake (``baked/<mesh>/low.glb``, ``normal.png``, ``height.png``) for a mesh with
  ``high = "..."``; its glTF is then made from the baked ``low.glb``, which carries the
  baked normal map and the tangents it was baked in (the material's normal map, if any,
  is not used on that mesh);
* nothing for a file that no material uses (the plan only reads what the scene names).

Steps are listed in dependency order (a step's dependencies come before it).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from bumptool.names import CONE_TECHNIQUE_MODE as TECHNIQUE_MODE
from bumptool.names import CONE_TECHNIQUES
from bumptool.pipeline.scene import (
    HEIGHT_TECHNIQUES,
    NORMAL_MAP_TECHNIQUES,
    PARALLAX_TECHNIQUES,
    TECHNIQUES,
    Material,
    Scene,
    check_outputs,
)

STEP_KINDS = ("normal", "pack", "cone", "preview", "gltf", "bake", "gpu")
BAKE_MAPS_BUILT = ("normal", "height")
"""What a bake step writes besides ``low.glb`` (``baked/<mesh>/``); the glTF takes the normal map."""


@dataclass
class Step:
    """One unit of work.

    id : "<kind>:<name>", unique in the plan.
    inputs : role -> absolute path of a source file named by the scene.
    deps : role -> id of the step whose first output feeds this role.
    outputs : paths relative to the output folder that the step must write
        (a preview step may write more files inside ``folder``).
    folder : for steps that own a whole folder (previews), its relative path.
    options : exactly the options this step's operation uses (they enter the cache key).
    why : one line saying why the scene needs this step.
    notes : decisions taken inside the step (unwrap, tangents), each with its reason.
    """

    id: str
    kind: str
    owner: str
    inputs: dict[str, str] = field(default_factory=dict)
    deps: dict[str, str] = field(default_factory=dict)
    outputs: list[str] = field(default_factory=list)
    folder: str | None = None
    options: dict[str, Any] = field(default_factory=dict)
    why: str = ""
    notes: dict[str, str] = field(default_factory=dict)
    error: str | None = None

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        if d["error"] is None:
            del d["error"]
        if d["folder"] is None:
            del d["folder"]
        return d


@dataclass
class Plan:
    """The steps in dependency order, and what the scene does not need (with why)."""

    scene: Scene
    out_dir: Path
    steps: list[Step] = field(default_factory=list)
    not_needed: list[dict[str, str]] = field(default_factory=list)
    previews: str = "used"

    def by_id(self) -> dict[str, Step]:
        return {s.id: s for s in self.steps}

    def skip(self, what: str, why: str) -> None:
        self.not_needed.append({"what": what, "why": why})


def preview_techniques(material: Material, mode: str) -> tuple[str, ...]:
    """Techniques previewed for ``material``: its own ('used') or all its inputs allow ('all')."""
    if mode == "none" or material.previews is False:
        return ()
    if mode == "used":
        return (material.technique,)
    if material.height is not None:
        return TECHNIQUES
    return ("flat", "normal") if material.normal is not None else ("flat",)


def make_plan(scene: Scene, out_dir: Path, *, previews: str | None = None,
              probe: Callable[[Path], dict] | None = None) -> Plan:
    """Plan the build of ``scene`` into ``out_dir``.

    previews : 'used' | 'all' | 'none'; None takes the scene's ``[defaults] previews``.
    probe : path -> {"uvs": bool, "tangents": bool} for a mesh file (see
        :mod:`bumptool.pipeline.probe`; "tangents" = the file has good tangents, kept
        unless an unwrap replaces the UVs); a probe failure fails only that mesh's step.
    Raises SceneError for duplicate outputs or cycles (an input that the build writes).
    """
    mode = previews or scene.defaults.previews
    plan = Plan(scene=scene, out_dir=Path(out_dir), previews=mode)
    owners: list[tuple[str, str]] = []
    for m in scene.materials.values():
        _plan_material(plan, m, mode, owners)
    used = {mesh.material for mesh in scene.meshes.values()}
    for m in scene.materials.values():
        if m.name not in used:
            plan.skip(f"mesh output for material {m.name!r}",
                      "no mesh uses this material (its textures and previews are still built)")
    for mesh in scene.meshes.values():
        _plan_mesh(plan, mesh, scene.materials[mesh.material], probe, owners)
    check_outputs(scene, owners, plan.out_dir)
    _check_order(plan)
    return plan


def _source(m: Material) -> str:
    return str(m.height)


def _plan_material(plan: Plan, m: Material, mode: str, owners: list[tuple[str, str]]) -> None:
    owner = f"materials.{m.name}"
    t = m.technique
    relief = {"depth": m.depth, "kernel": m.kernel, "edges": m.edges,
              "invert": bool(m.invert) != bool(m.height_is_depth), "channel": m.channel}
    if t in NORMAL_MAP_TECHNIQUES and m.normal is None:
        rel = f"textures/{m.name}_normal.png"
        plan.steps.append(Step(
            id=f"normal:{m.name}", kind="normal", owner=owner, inputs={"height": _source(m)}, outputs=[rel],
            options={**relief, "convention": m.convention, "bits": m.bits},
            why=f"technique {t!r} shades with a normal map; built from {Path(_source(m)).name}"))
        owners.append((rel, owner))
    elif t in NORMAL_MAP_TECHNIQUES:
        plan.skip(f"normal map for material {m.name!r}",
                  f"the material brings its own ({m.normal.name}), used as it is")
    else:
        plan.skip(f"normal map for material {m.name!r}", f"technique {t!r} uses no normal map")
    if t in PARALLAX_TECHNIQUES:
        rel = f"textures/{m.name}_packed.png"
        inputs = {"height": _source(m)}
        if m.normal is not None:
            inputs["normal"] = str(m.normal)
        plan.steps.append(Step(
            id=f"pack:{m.name}", kind="pack", owner=owner, inputs=inputs, outputs=[rel],
            options={**relief, "alpha": m.alpha, "convention": m.convention, "bits": m.bits or 16},
            why=f"parallax technique {t!r} reads normal + depth from one texture"))
        owners.append((rel, owner))
    else:
        plan.skip(f"packed texture for material {m.name!r}", f"technique {t!r} is not a parallax technique")
    _plan_gpu(plan, m, owners)
    _plan_cone(plan, m, owners)
    techniques = preview_techniques(m, mode)
    if not techniques:
        reason = "previews = none" if mode == "none" else "the material sets previews = false"
        plan.skip(f"previews of material {m.name!r}", reason)
        return
    folder = f"previews/{m.name}"
    inputs: dict[str, str] = {}
    deps: dict[str, str] = {}
    if m.base_color is not None:
        inputs["diffuse"] = str(m.base_color)
    if f"pack:{m.name}" in plan.by_id():
        deps["packed"] = f"pack:{m.name}"  # the pack holds the normal map and the depth
    else:
        if m.height is not None:
            inputs["height"] = _source(m)
        if m.normal is not None:
            inputs["normal"] = str(m.normal)
        elif f"normal:{m.name}" in plan.by_id():
            deps["normal"] = f"normal:{m.name}"
    notes = _preview_cone(m, techniques, deps)
    outputs = [f"{folder}/{x}.png" for x in techniques]
    plan.steps.append(Step(
        id=f"preview:{m.name}", kind="preview", owner=owner, inputs=inputs, deps=deps, outputs=outputs, folder=folder,
        options=_preview_options(plan, m, techniques, packed="packed" in deps),
        why=(f"preview of technique {m.technique!r}, the one in use" if mode == "used"
             else "previews = all: every technique its inputs allow"), notes=notes))
    for rel in outputs:
        owners.append((rel, owner))


def _plan_gpu(plan: Plan, m: Material, owners: list[tuple[str, str]]) -> None:
    """One ``gpu:<m>:<texture>.<format>.<container>`` step per entry of the material's ``gpu`` list.

    The texture is the material's normal map (built by ``normal:<m>`` or given) or its pack (``pack:<m>``);
    an entry naming a texture the material does not have fails that step alone, with the reason.
    """
    from bumptool.pipeline.scene import parse_gpu_entry

    owner = f"materials.{m.name}"
    ids = plan.by_id()
    for entry in m.gpu:
        texture, fmt, container = parse_gpu_entry(entry)
        has_normal = m.normal is not None or f"normal:{m.name}" in ids
        texture = texture or ("normal" if has_normal else "packed")
        rel = f"textures/{m.name}_{texture}.{fmt}.{container}"
        step = Step(id=f"gpu:{m.name}:{texture}.{fmt}.{container}", kind="gpu", owner=owner, outputs=[rel],
                    options={"format": fmt, "mips": "all", "quality": "balanced"},
                    why=f"gpu = {entry!r}: the {texture} map as {fmt} with its mip chain in {container.upper()}")
        if texture == "normal" and f"normal:{m.name}" in ids:
            step.deps = {"map": f"normal:{m.name}"}
        elif texture == "normal" and m.normal is not None:
            step.inputs = {"map": str(m.normal)}
        elif texture == "packed" and f"pack:{m.name}" in ids:
            step.deps = {"map": f"pack:{m.name}"}
        else:
            step.error = (f"{plan.scene.path}: materials.{m.name}.gpu: {entry!r} asks for the {texture} map, "
                          f"but technique {m.technique!r} gives this material none")
        plan.steps.append(step)
        owners.append((rel, owner))


def _plan_cone(plan: Plan, m: Material, owners: list[tuple[str, str]]) -> None:
    """``cone:<m>`` writes ``textures/<m>_cone.png`` for ``cone = MODE``: ``bumptool cone HEIGHT --MODE --depth S``.

    Its options are those of the command: the material's depth S, edges, channel, bits (8 unless the
    material sets 16) and whether the map is read as a depth (a depth map, or ``invert``).
    """
    if m.cone is None:
        if m.technique in CONE_TECHNIQUES:
            plan.skip(f"cone map for material {m.name!r}",
                      "no cone key: the preview bakes the cone map it steps by on the fly")
        return
    owner = f"materials.{m.name}"
    rel = f"textures/{m.name}_cone.png"
    plan.steps.append(Step(
        id=f"cone:{m.name}", kind="cone", owner=owner, inputs={"height": _source(m)}, outputs=[rel],
        options={"mode": m.cone, "depth": m.depth, "edges": m.edges, "channel": m.channel, "bits": m.bits or 8,
                 "invert": bool(m.invert) != bool(m.height_is_depth)},
        why=f"cone = {m.cone!r}: the {m.cone} cone map of {Path(_source(m)).name} at depth {m.depth:g}"))
    owners.append((rel, owner))


def _preview_cone(m: Material, techniques, deps: dict[str, str]) -> dict[str, str]:
    """Feed the material's cone map to its preview (role ``cone``) when a previewed technique steps by its mode.

    Returns the step's notes: where each previewed cone technique's map comes from.
    """
    cone_techniques = [t for t in techniques if t in CONE_TECHNIQUES]
    if not cone_techniques:
        return {}
    served = [t for t in cone_techniques if m.cone is not None and TECHNIQUE_MODE[t] == m.cone]
    if served:
        deps["cone"] = f"cone:{m.name}"
    why = [f"{t} steps by textures/{m.name}_cone.png (cone:{m.name})" if t in served
           else f"{t} bakes its {TECHNIQUE_MODE[t]} map on the fly"
           + (f" (the material's cone map is {m.cone})" if m.cone else " (no cone key)")
           for t in cone_techniques]
    return {"cone map": "; ".join(why)}


def _preview_options(plan: Plan, m: Material, techniques, *, packed: bool) -> dict[str, Any]:
    """Only what the preview reads: a pack brings its own depth and alpha (its key covers them)."""
    d = plan.scene.defaults
    options: dict[str, Any] = {"techniques": list(techniques), "size": d.preview_size, "tilt": d.preview_tilt,
                               "convention": m.convention}
    if not packed and m.height is not None:
        options["flip_height"] = bool(m.height_is_depth) != bool(m.invert)
        if any(t in HEIGHT_TECHNIQUES for t in techniques):
            options["depth"] = m.depth
    return options


def _plan_bake(plan: Plan, mesh, m: Material, owners: list[tuple[str, str]]) -> None:
    """A mesh with ``high``: bake HIGH onto it, then its glTF from the baked low.glb (UVs, tangents, normal map)."""
    owner = f"meshes.{mesh.name}"
    folder = f"baked/{mesh.name}"
    outputs = [f"{folder}/low.glb"] + [f"{folder}/{x}.png" for x in BAKE_MAPS_BUILT]
    plan.steps.append(Step(
        id=f"bake:{mesh.name}", kind="bake", owner=owner, inputs={"high": str(mesh.high), "low": str(mesh.source)},
        outputs=outputs, options={"maps": list(BAKE_MAPS_BUILT), "size": plan.scene.defaults.bake_size,
                                  "unwrap": mesh.unwrap},
        why=f"mesh {mesh.name!r} has high = {mesh.high.name}: its normal map is baked from it"))
    owners.extend((rel, owner) for rel in outputs)
    inputs = {} if m.base_color is None else {"base_color": str(m.base_color)}
    step = Step(id=f"gltf:{mesh.name}", kind="gltf", owner=owner, inputs=inputs, deps={"mesh": f"bake:{mesh.name}"},
                outputs=[mesh.output], options={"unwrap": "never"},
                why=f"mesh {mesh.name!r} with material {m.name!r} and the normal map baked from {mesh.high.name}",
                notes={"unwrap": "in the bake: low.glb has the UVs the maps were baked in",
                       "tangents": "kept: low.glb's, the frame the normal map was baked in"})
    plan.skip(f"unwrap of mesh {mesh.name!r}", "done by the bake if needed (low.glb has UVs)")
    owners.append((mesh.output, owner))
    plan.steps.append(step)


def _plan_mesh(plan: Plan, mesh, m: Material, probe, owners: list[tuple[str, str]]) -> None:
    if mesh.high is not None:
        _plan_bake(plan, mesh, m, owners)
        return
    owner = f"meshes.{mesh.name}"
    steps = plan.by_id()
    inputs = {"mesh": str(mesh.source)}
    deps: dict[str, str] = {}
    if m.base_color is not None:
        inputs["base_color"] = str(m.base_color)
    if f"pack:{m.name}" in steps:
        deps["packed"] = f"pack:{m.name}"  # the glTF's normal and relief textures both come from the pack
    elif m.technique in NORMAL_MAP_TECHNIQUES:
        if m.normal is not None:
            inputs["normal_map"] = str(m.normal)
        else:
            deps["normal_map"] = f"normal:{m.name}"
    elif m.technique in HEIGHT_TECHNIQUES and m.height is not None:
        inputs["height"] = str(m.height)  # bump/emboss: the height travels in the glTF extras
    textured = bool(inputs.keys() - {"mesh"}) or bool(deps)
    step = Step(id=f"gltf:{mesh.name}", kind="gltf", owner=owner, inputs=inputs, deps=deps, outputs=[mesh.output],
                why=f"mesh {mesh.name!r} with material {m.name!r}")
    owners.append((mesh.output, owner))
    info = {"uvs": None, "tangents": None}
    if probe is not None:
        try:
            info = probe(mesh.source)
        except Exception as e:  # noqa: BLE001 - one bad mesh fails only its own step
            step.error = str(e) if str(e).startswith(str(mesh.source)) else f"{mesh.source}: {e}"
    src = mesh.source.name
    if mesh.unwrap == "force":
        unwrap, step.notes["unwrap"] = "force", "forced by the scene (unwrap = \"force\")"
    elif not textured:
        unwrap, step.notes["unwrap"] = "never", f"not needed: material {m.name!r} has no textures"
    elif info.get("uvs") is False:
        if mesh.unwrap == "never":
            step.error = step.error or (f"{mesh.source}: mesh has no UVs, material {m.name!r} is textured "
                                        'and the scene says unwrap = "never"')
        unwrap, step.notes["unwrap"] = "auto", f"material {m.name!r} is textured and {src} has no UVs"
    elif info.get("uvs") is None:
        unwrap, step.notes["unwrap"] = "auto", f"if {src} has no UVs (not probed)"
    else:
        unwrap, step.notes["unwrap"] = "never", f"not needed: {src} has UVs"
    if unwrap == "never":
        plan.skip(f"unwrap of mesh {mesh.name!r}", step.notes["unwrap"].removeprefix("not needed: "))
    options: dict[str, Any] = {"unwrap": unwrap}
    if m.technique in NORMAL_MAP_TECHNIQUES:
        if info.get("tangents") and unwrap == "never":
            step.notes["tangents"] = f"kept: {src} has good tangents"
            plan.skip(f"tangents of mesh {mesh.name!r}", f"{src}'s own tangents are good and kept")
        elif info.get("tangents"):
            step.notes["tangents"] = (f"computed: material {m.name!r} has a normal map "
                                      f"and the unwrap replaces {src}'s UVs")
        elif info.get("tangents_stored"):
            step.notes["tangents"] = (f"computed: material {m.name!r} has a normal map and {src}'s tangents "
                                      f"are not usable ({info['tangents_reason']})")
        else:
            step.notes["tangents"] = f"computed: material {m.name!r} has a normal map and {src} has no tangents"
        options["weighting"] = mesh.weighting
    else:
        step.notes["tangents"] = f"none: material {m.name!r} has no normal map"
        plan.skip(f"tangents of mesh {mesh.name!r}", f"material {m.name!r} has no normal map")
    if m.technique in PARALLAX_TECHNIQUES:
        options.update(technique=m.technique, depth=m.depth, alpha=m.alpha)
    elif "height" in inputs:
        options.update(technique=m.technique, depth=m.depth, alpha=m.alpha,
                       invert=bool(m.invert) != bool(m.height_is_depth), channel=m.channel)
    step.options = options
    plan.steps.append(step)


def _check_order(plan: Plan) -> None:
    """Every dependency must come earlier in the list (so the list is a topological order)."""
    seen: set[str] = set()
    for s in plan.steps:
        for dep in s.deps.values():
            if dep not in seen:
                raise RuntimeError(f"plan bug: {s.id} depends on {dep}, which is not planned before it")
        seen.add(s.id)
