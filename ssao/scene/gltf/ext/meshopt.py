"""EXT_meshopt_compression: buffer views compressed by meshoptimizer's codecs (gltfpack -c,
gltf-transform meshopt), decoded by the `meshoptimizer` package (pip extra [compression]):
the vertex codec (ATTRIBUTES), the index codecs (TRIANGLES, INDICES) and the octahedral,
quaternion and exponential filters. Every parameter is checked against the extension's
rules and the decoded size against the limits before the decoder runs or allocates.
KHR_meshopt_compression (gltfpack -cz), its ratified successor, has the same fields and is
read the same way (its version-1 vertex codec included); its COLOR filter is refused, the
package having no decoder for it.

A view whose buffer is not a fallback placeholder (`"fallback": true`, no data) is read
uncompressed when the decoder is missing, as the extension allows for optional use."""
from __future__ import annotations

import numpy as np

from .. import limits
from ..validation import nbytes, show
from . import missing_decoder

NAME = "EXT_meshopt_compression"
KHR_NAME = "KHR_meshopt_compression"
MODES = ("ATTRIBUTES", "TRIANGLES", "INDICES")
FILTERS = ("NONE", "OCTAHEDRAL", "QUATERNION", "EXPONENTIAL")


def _decoder():
    try:
        import meshoptimizer
    except ImportError:
        return None
    return meshoptimizer


def is_fallback(buffer: dict) -> bool:
    """A buffer that only reserves room for decoded data (it may have no bytes)."""
    ext = buffer.get("extensions")
    return isinstance(ext, dict) and any(isinstance(ext.get(n), dict) and ext[n].get("fallback") is True
                                         for n in (NAME, KHR_NAME))


def decode_view(views, v: int, ext, name: str = NAME) -> tuple[bytes, int | None]:
    """The decoded bytes of bufferView v and their stride (None for index data)."""
    ck = views.ck
    what = f"bufferView {v} {name}"
    ext = ck.obj(ext, what)
    view = views.views[v]
    b = ck.index(ext, "buffer", f"{what} buffer", len(views.buffers), "buffers", required=True)
    off = ck.integer(ext, "byteOffset", f"{what} byteOffset", default=0)
    length = ck.integer(ext, "byteLength", f"{what} byteLength", lo=1, required=True)
    stride = ck.integer(ext, "byteStride", f"{what} byteStride", lo=1, hi=256, required=True)
    count = ck.integer(ext, "count", f"{what} count", lo=1, required=True)
    mode = ext.get("mode")
    filt = ext.get("filter", "NONE")
    if mode not in MODES:
        ck.fail(f"{what} mode {show(mode, 30)} is not one of {', '.join(MODES)}")
    if filt == "COLOR" and name == KHR_NAME:
        ck.fail(f"{what}: the COLOR filter is not supported (the meshoptimizer package has no decoder for it)")
    if filt not in FILTERS:
        ck.fail(f"{what} filter {show(filt, 30)} is not one of {', '.join(FILTERS)}")
    if is_fallback(views.buffers[b]):
        ck.fail(f"{what} reads its compressed data from buffer {b}, a fallback buffer")
    blen = views.buffer_length(b)
    if off + length > blen:
        ck.fail(f"{what} spans bytes {off}..{off + length} of buffer {b}, which has {blen}")
    if mode == "ATTRIBUTES":
        if stride % 4:
            ck.fail(f"{what} byteStride {stride} must be a multiple of 4 for ATTRIBUTES")
        need = {"OCTAHEDRAL": (4, 8), "QUATERNION": (8,)}.get(filt)
        if need and stride not in need:
            ck.fail(f"{what}: the {filt} filter needs byteStride {' or '.join(map(str, need))}, got {stride}")
    else:
        if stride not in (2, 4):
            ck.fail(f"{what} byteStride {stride} must be 2 or 4 for {mode}")
        if filt != "NONE":
            ck.fail(f"{what}: filter {filt} applies to ATTRIBUTES only")
        if mode == "TRIANGLES" and count % 3:
            ck.fail(f"{what}: {count} indices do not make whole triangles")
    size = count * stride
    if "byteStride" in view and mode == "ATTRIBUTES" and view["byteStride"] != stride:
        ck.fail(f"{what} byteStride {stride} differs from the bufferView's {view['byteStride']}")
    if size < view["byteLength"]:
        ck.fail(f"{what} decodes to {size} bytes ({count} x {stride}), the bufferView declares "
                f"{view['byteLength']}")
    if size > limits.MAX_BUFFER_BYTES:
        ck.fail(f"{what} would decode to {nbytes(size)} ({count:,} x {stride} bytes), over the "
                f"{nbytes(limits.MAX_BUFFER_BYTES)} limit")
    lib = _decoder()
    if lib is None:
        parent = views.buffers[view["buffer"]]
        if is_fallback(parent):
            missing_decoder(ck, name, "meshoptimizer")
        start = view.get("byteOffset", 0)  # optional use: the uncompressed copy is there
        return views.buffer_data(view["buffer"])[start:start + view["byteLength"]], view.get("byteStride")
    views.reserve_decoded(size, what)
    src = views.buffer_data(b)[off:off + length]
    try:
        if mode == "ATTRIBUTES":
            out = lib.decode_vertex_buffer(count, stride, src, dtype=np.dtype((np.uint8, stride)))
            if filt == "OCTAHEDRAL":
                out = lib.decode_filter_oct(out, count, stride)
            elif filt == "QUATERNION":
                out = lib.decode_filter_quat(out, count, stride)
            elif filt == "EXPONENTIAL":
                out = lib.decode_filter_exp(out, count, stride)
            return np.ascontiguousarray(out).tobytes(), stride
        # The index codecs' encoding does not depend on the index size: decode to 32 bits.
        fn = lib.decode_index_buffer if mode == "TRIANGLES" else lib.decode_index_sequence
        idx = fn(count, 4, src)
        return idx.astype("<u2" if stride == 2 else "<u4").tobytes(), None
    except (RuntimeError, ValueError) as exc:
        ck.fail(f"{what}: the compressed data does not decode ({' '.join(str(exc).split())[:80]})")


def decode_khr_view(views, v: int, ext) -> tuple[bytes, int | None]:
    return decode_view(views, v, ext, KHR_NAME)
