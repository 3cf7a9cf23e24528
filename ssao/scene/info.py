"""`ssao info SCENE`: what a scene file holds and what ssao will do with each part of it
(meshes, triangles, instances, materials, textures, cameras, extensions), as a dict (JSON) or
text. Reads the file with the same checks as a render; needs no GL."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from . import materials as mt


def _material(m: mt.Material) -> dict:
    if m is mt.DEFAULT_MATERIAL:
        does = "no material: the sample's green"
    elif m.alpha_mode == "MASK":
        does = f"cut-out: texels with alpha below {m.alpha_cutoff:g} are not drawn"
    elif m.alpha_mode == "BLEND":
        does = f"BLEND drawn as a cut-out below alpha {mt.BLEND_CUTOFF:g} (no blending)"
    else:
        does = "opaque"
    does += "; double-sided" if m.double_sided else "; single-sided (back faces culled, unless --no-cull-back-faces)"
    if m.unlit:
        does += "; unlit (KHR_materials_unlit: its base colour, unshaded)"
    if m.normal_map is not None:
        does += ("; its normal map unused (unlit)" if m.unlit else
                 f"; normal map, scale {m.normal_map.factor:g} (off with --no-normal-maps)")
    if m.occlusion is not None:
        does += f"; baked AO, strength {m.occlusion.factor:g} (off with --no-baked-ao)"
    slot = (lambda t: {"size": list(t.texture.size), "factor": t.factor} if t is not None else None)
    return {"name": m.name, "base_color": [round(x, 4) for x in m.base_color],
            "texture": list(m.texture.size) if m.texture is not None else None,
            "normal_texture": slot(m.normal_map), "occlusion_texture": slot(m.occlusion), "unlit": m.unlit,
            "alpha_mode": m.alpha_mode, "alpha_cutoff": m.alpha_cutoff if m.alpha_mode == "MASK" else None,
            "double_sided": m.double_sided, "ssao": does}


def _normals(scene) -> str:
    """What Scene3D shades the colour with, mesh by mesh."""
    n = len(scene.meshes)
    if scene.normals is None:
        return "flat: the file has no vertex normals (the triangles' own, as glTF asks)"
    smooth = sum(1 for v in scene.normals if v is not None and np.any(v))
    return f"the file's vertex normals on {smooth} of {n} meshes" + ("" if smooth == n else " (the others flat)")


# What a glTF file may hold that ssao reads but does not draw, and why.
IGNORED = {
    "metallic_roughness": "metallicRoughness factors and textures (the sample's light is diffuse)",
    "emissive": "emissive factors and textures (emission is not drawn)",
    "animations": "animations (the file's rest pose is drawn)",
    "skins": "skins (the rest pose is drawn)",
    "morph_targets": "morph targets (the base mesh is drawn)",
    "lights": "KHR_lights_punctual lights (Scene3D has the sample's fixed light)",
    "points_lines": "points and lines (only triangles are drawn)",
}


def _ignored(doc: dict) -> list[dict]:
    """The parts of the glTF document ssao does not draw, each with its count."""
    mats = [m for m in doc.get("materials", []) if isinstance(m, dict)]
    pbr = [m.get("pbrMetallicRoughness") if isinstance(m.get("pbrMetallicRoughness"), dict) else {} for m in mats]
    prims = [p for mesh in doc.get("meshes", []) if isinstance(mesh, dict)
             for p in mesh.get("primitives", []) if isinstance(p, dict)]
    ext = doc.get("extensions") if isinstance(doc.get("extensions"), dict) else {}
    lights = ext.get("KHR_lights_punctual", {}).get("lights", []) if isinstance(ext.get("KHR_lights_punctual"), dict) else []
    counts = {
        "metallic_roughness": sum(1 for p in pbr if any(k in p for k in ("metallicFactor", "roughnessFactor",
                                                                         "metallicRoughnessTexture"))),
        "emissive": sum(1 for m in mats if "emissiveTexture" in m or any(m.get("emissiveFactor") or [])),
        "animations": len(doc.get("animations", []) or []),
        "skins": len(doc.get("skins", []) or []),
        "morph_targets": sum(1 for p in prims if p.get("targets")),
        "lights": len(lights) if isinstance(lights, list) else 0,
        "points_lines": sum(1 for p in prims if p.get("mode", 4) in (0, 1, 2, 3)),
    }
    return [{"what": k, "count": c, "ssao": IGNORED[k]} for k, c in counts.items() if c]


def _camera(cam) -> str:
    if cam is None:
        return "none: the view frames the scene's bounds (60 degree field of view)"
    if cam.kind == "orthographic":
        return f"the file's first camera: orthographic, ymag {cam.ymag:g}"
    return f"the file's first camera: perspective, yfov {math.degrees(cam.yfov):.1f} degrees"


def describe(name_or_path, scene_index: int | None = None) -> dict:
    """A summary of a scene file (bundled name or path). Raises UserError like load_scene."""
    from .scene import _quiet, load_scene, resolve_scene_path, scene_from_gltf

    path = resolve_scene_path(str(name_or_path))
    out = {"file": str(path), "format": path.suffix.lower().lstrip(".").upper()}
    if out["format"] not in ("GLTF", "GLB"):
        scene = load_scene(path, scene_index)
    else:
        from .gltf import read_gltf
        from .gltf.ext import handling

        with _quiet():
            g = read_gltf(path, scene_index)
        scene = scene_from_gltf(g, path)
        doc = g.doc
        scenes = doc.get("scenes", [])
        out["format"] = "glTF 2.0" + (" (binary)" if path.suffix.lower() == ".glb" else "")
        out["generator"] = str(doc["asset"].get("generator", ""))[:80] or None
        out["scene"] = {"shown": g.scene_index, "count": len(scenes)}
        out["file_meshes"] = len(doc.get("meshes", []))
        out["file_triangles"] = g.triangles
        out["instances"] = g.instances
        out["cameras_in_file"] = len(doc.get("cameras", []))
        out["textures_in_file"] = len(doc.get("textures", []))
        required = set(g.extensions_required)
        out["extensions"] = [{"name": n, "required": n in required, "ssao": handling(n, n in required)}
                             for n in dict.fromkeys(g.extensions_used + g.extensions_required)]
        out["ignored"] = _ignored(doc)
    out["meshes"] = len(scene.meshes)
    out["triangles"] = scene.triangle_count
    out["vertices"] = int(sum(len(p) for _, p, _ in scene.meshes))
    out["bounds"] = [[round(float(x), 6) for x in row] for row in scene.bounds]
    out["camera"] = _camera(scene.camera)
    out["materials"] = [_material(m) for m in scene.materials]
    textures = {id(m.texture): m.texture for m in scene.materials if m.texture is not None}
    out["textures"] = [{"name": t.name, "size": list(t.size)} for t in textures.values()]
    for m in scene.materials:  # the normal and occlusion maps are data (linear), not colour
        for kind, slot in (("normal", m.normal_map), ("occlusion", m.occlusion)):
            if slot is not None and id(slot.texture) not in textures:
                textures[id(slot.texture)] = slot.texture
                out["textures"].append({"name": slot.texture.name, "size": list(slot.texture.size), "use": kind})
    for t in out["textures"]:
        t.setdefault("use", "base colour")
    out["colour"] = ("base colour x the sample's light (materials)" if scene.looks is not None
                     else "the sample's green (no materials)")
    if any(m.normal_map is not None for m in scene.materials):
        out["colour"] += ", the light bent by the normal maps"
    if any(m.occlusion is not None for m in scene.materials):
        out["colour"] += ", x the baked AO of the occlusion textures"
    out["normals"] = _normals(scene)
    return out


def format_text(info: dict) -> str:
    """`describe`'s dict as aligned text."""
    lines = [f"file        {info['file']}", f"format      {info['format']}"]
    if info.get("generator"):
        lines.append(f"generator   {info['generator']}")
    if "scene" in info:
        sc = info["scene"]
        shown = "-" if sc["shown"] is None else sc["shown"]
        lines.append(f"scene       {shown} of {sc['count']} (--scene-index N picks another)")
    lines.append(f"meshes      {info['meshes']} drawn" + (f" ({info['file_meshes']} in the file, "
                                                           f"{info['instances']} GPU instances)" if "file_meshes" in info else ""))
    lines.append(f"triangles   {info['triangles']:,} drawn, {info['vertices']:,} vertices")
    lines.append(f"bounds      {info['bounds'][0]} .. {info['bounds'][1]}")
    lines.append(f"camera      {info['camera']}" + (f" ({info['cameras_in_file']} in the file)"
                                                    if info.get("cameras_in_file") else ""))
    lines.append(f"colour      {info['colour']}")
    lines.append(f"normals     {info['normals']} (the AO uses the triangles' own)")
    lines.append(f"materials   {len(info['materials'])}")
    for m in info["materials"]:
        tex = f", texture {m['texture'][0]}x{m['texture'][1]}" if m["texture"] else ""
        lines.append(f"  {m['name'][:40]:<24} base {m['base_color']}{tex}: {m['ssao']}")
    lines.append(f"textures    {len(info['textures'])}")
    for t in info["textures"]:
        space = "sRGB" if t["use"] == "base colour" else "linear"
        lines.append(f"  {t['name'][:40]:<24} {t['size'][0]}x{t['size'][1]} ({t['use']}, {space})")
    if "extensions" in info:
        lines.append(f"extensions  {len(info['extensions'])}")
        for e in info["extensions"]:
            lines.append(f"  {e['name']:<34} {'required' if e['required'] else 'used    '}  {e['ssao']}")
    if "ignored" in info:
        lines.append(f"ignored     {len(info['ignored'])}" + ("" if info["ignored"] else " (nothing the file holds)"))
        for e in info["ignored"]:
            lines.append(f"  {e['ssao']}: {e['count']}")
    return "\n".join(lines)
