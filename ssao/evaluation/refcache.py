"""A disk cache of ray-traced references (`ssao.evaluation.reference`), so that compare, tune and the
quality tables compute each truth once.

The key is a sha256 of everything the image depends on: the scene's triangles (positions
and indices, bit for bit, after any translation), the camera (pose, lens, clip planes), the
size, radius, spp, weighting, attenuation, seed, whether the occlusion breakdown was traced,
and `reference.REFERENCE_VERSION`; for a scene with alpha cut-outs (or back faces culled)
also what the tracer sees through (`reference.Visibility.digest`: vertex alpha and texture
coordinates, cutoffs, the textures' alpha and samplers), so a scene without them keeps the
key it always had. Entries are .npz files in `$SSAO_CACHE_DIR/references`
(default `~/.cache/ssao/references`), written atomically; a damaged entry is recomputed."""
from __future__ import annotations

import hashlib
import os
import zipfile
from pathlib import Path

import numpy as np

from .reference import REFERENCE_VERSION, ReferenceResult, Visibility, reference_ao

_ARRAYS = ("ao", "depth", "stderr", "position", "normal", "occ_offscreen", "occ_hidden")
RATES = "rates.json"   # the last trace's rays per second, for the next estimate
# Before any trace on a machine: Embree's rate on the bundled scenes and a real model at 160x120
# (2 cores, loaded: 0.5-2 M rays/s, nearest-hit tracing for the breakdown the slower), per core.
TYPICAL_RAYS_PER_S_PER_CORE = 4e5


def cache_root() -> Path:
    env = os.environ.get("SSAO_CACHE_DIR")
    return (Path(env).expanduser() if env else Path.home() / ".cache" / "ssao") / "references"


def scene_hash(scene) -> str:
    """sha256 of the scene's triangles: positions and indices of every mesh, in order."""
    h = hashlib.sha256()
    for _, pos, idx in scene.meshes:
        p = np.ascontiguousarray(pos, dtype=np.float32)
        i = np.ascontiguousarray(idx, dtype=np.uint32)
        h.update(np.int64(len(p)).tobytes() + p.tobytes() + np.int64(len(i)).tobytes() + i.tobytes())
    return h.hexdigest()


def reference_key(scene, camera, width, height, *, radius, spp, weighting, attenuation, seed,
                  breakdown, cull_back_faces: bool = True) -> str:
    """The cache key of one reference (see the module docstring)."""
    h = hashlib.sha256()
    cam = (camera.kind, float(camera.yfov), float(camera.ymag), float(camera.znear), float(camera.zfar))
    parts = ("ssao-reference", REFERENCE_VERSION, scene_hash(scene), cam, int(width), int(height),
             float(radius), int(spp), str(weighting), float(attenuation), int(seed), bool(breakdown))
    vis = Visibility.of(scene, cull_back_faces)
    if vis is not None:  # only then: the keys of scenes traced as solid triangles stay as they were
        parts += ("visibility", vis.digest())
    h.update(repr(parts).encode())
    h.update(np.ascontiguousarray(camera.pose, dtype=np.float64).tobytes())
    return h.hexdigest()


def _load(path: Path, meta: dict) -> ReferenceResult | None:
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: (z[k] if k in z.files else None) for k in _ARRAYS}
            seconds = float(z["seconds"]) if "seconds" in z.files else 0.0
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError):
        return None
    if any(arrays[k] is None for k in _ARRAYS[:5]):
        return None
    return ReferenceResult(**arrays, **meta, seconds=seconds)


def cache_path(scene, camera, width: int, height: int, *, radius: float, spp: int, weighting: str = "cosine",
               attenuation: float = 1.0, seed: int = 0, breakdown: bool = False,
               cull_back_faces: bool = True) -> Path:
    """Where the cache keeps this reference (it may not be there yet)."""
    key = reference_key(scene, camera, width, height, radius=radius, spp=spp, weighting=weighting,
                        attenuation=attenuation, seed=seed, breakdown=breakdown, cull_back_faces=cull_back_faces)
    return cache_root() / f"{key}.npz"


def trace_rate(breakdown: bool) -> tuple[float, bool]:
    """(rays per second, measured here): the last trace's of this kind on this machine, else a
    typical rate for its cores."""
    import json

    try:
        rate = float(json.loads((cache_root() / RATES).read_text())["breakdown" if breakdown else "any_hit"])
        if rate > 0:
            return rate, True
    except (OSError, ValueError, KeyError, TypeError):
        pass
    return TYPICAL_RAYS_PER_S_PER_CORE * (os.cpu_count() or 1), False


def _record_rate(breakdown: bool, rays: float, seconds: float) -> None:
    import json

    if seconds <= 0 or rays < 1e5:  # too small to say anything of the rate
        return
    path = cache_root() / RATES
    try:
        rates = json.loads(path.read_text())
        rates = rates if isinstance(rates, dict) else {}
    except (OSError, ValueError):
        rates = {}
    rates["breakdown" if breakdown else "any_hit"] = rays / seconds
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text(json.dumps(rates))
        os.replace(tmp, path)
    except OSError:
        pass


def plan_text(views: int, to_trace: int, width: int, height: int, *, spp: int, breakdown: bool,
              use_cache: bool = True) -> str:
    """The line said before truths are got: how many come from the cache, how many are traced,
    and about how long that takes."""
    from .progress import count, duration

    what = f"{views} truth(s)" if views > 1 else "the truth"
    head = f"{what} at {width}x{height}, {spp} spp"
    if to_trace == 0:
        return f"{head}: {'all ' if views > 1 else ''}read from the cache ({cache_root()})"
    rays = to_trace * width * height * spp
    rate, measured = trace_rate(breakdown)
    source = "this machine's last trace" if measured else f"typical for {os.cpu_count() or 1} cores"
    if not use_cache:
        got = "--no-cache"
    elif views > to_trace:
        got = f"{views - to_trace} read from the cache ({cache_root()})"
    else:
        got = "not in the cache yet" if views == 1 else "none in the cache yet"
    tracing = f"tracing {to_trace}" if views > 1 else "tracing it"
    return (f"{head}: {got}; {tracing}: up to {count(rays)} rays (a sample's ray for each surface pixel), at most "
            f"about {duration(rays / rate)} at {count(rate)} rays/s ({source})")


def cached_reference(scene, camera, width: int, height: int, *, radius: float, spp: int = 1024,
                     weighting: str = "cosine", attenuation: float = 1.0, seed: int = 0,
                     breakdown: bool = False, progress: bool = False, use_cache: bool = True,
                     log=None, cull_back_faces: bool = True, label: str | None = None
                     ) -> tuple[ReferenceResult, bool]:
    """(`reference.reference_ao` result, whether it came from the cache). Computes and stores
    it on a miss. `seconds` is the time the computation took when it was made."""
    path = cache_path(scene, camera, width, height, radius=radius, spp=spp, weighting=weighting,
                      attenuation=attenuation, seed=seed, breakdown=breakdown, cull_back_faces=cull_back_faces)
    meta = {"spp": int(spp), "weighting": weighting, "radius": float(radius), "attenuation": float(attenuation),
            "seed": int(seed)}
    if use_cache and path.is_file():
        res = _load(path, meta)
        if res is not None:
            return res, True
    res = reference_ao(scene, camera, width, height, radius=radius, spp=spp, weighting=weighting,
                       attenuation=attenuation, seed=seed, progress=progress, breakdown=breakdown,
                       cull_back_faces=cull_back_faces, label=label)
    _record_rate(breakdown, float(res.foreground.sum()) * spp, res.seconds)
    if use_cache:
        arrays = {k: getattr(res, k) for k in _ARRAYS if getattr(res, k) is not None}
        arrays["position"] = arrays["position"].astype(np.float32)
        arrays["normal"] = arrays["normal"].astype(np.float32)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        with open(tmp, "wb") as f:
            np.savez_compressed(f, seconds=np.float64(res.seconds), **arrays)
        os.replace(tmp, path)
        if log:
            log(f"reference cached: {path}")
    return res, False


def _for(scene, settings) -> dict:
    """The size, radius, attenuation and back-face culling of a render with `settings`."""
    from ..render.constants import ao_radius

    w, h = settings.size
    return {"width": w, "height": h, "radius": ao_radius(settings.ao, scene.diagonal),
            "attenuation": settings.ao.attenuation, "cull_back_faces": settings.cull_back_faces}


def cached_reference_for(scene, camera, settings, **kw) -> tuple[ReferenceResult, bool]:
    """`cached_reference` with the radius, attenuation, size and back-face culling of a render
    with `settings`."""
    return cached_reference(scene, camera, **_for(scene, settings), **kw)


def is_cached_for(scene, camera, settings, *, spp: int, weighting: str = "cosine", seed: int = 0,
                  breakdown: bool = False) -> bool:
    """Whether `cached_reference_for` with these arguments would read the cache."""
    return cache_path(scene, camera, **_for(scene, settings), spp=spp, weighting=weighting, seed=seed,
                      breakdown=breakdown).is_file()
