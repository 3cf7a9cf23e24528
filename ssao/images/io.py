"""Image file I/O for the whole project, through OpenImageIO.

Arrays are numpy, shaped ``H x W x C`` (row 0 is the top of the image).

Reading (``read_image``) accepts anything OpenImageIO can read and always
returns float32 values exactly as stored in the file, normalised the usual
OIIO way (8-bit 255 -> 1.0, 16-bit 65535 -> 1.0, float stays float).  Alpha
is *not* premultiplied on read and *not* un-premultiplied on write
(``oiio:UnassociatedAlpha``), so what you write is what you read back.

Writing (``write_image``) picks the pixel type from the extension:

=============  ======================  =======================
extension      float input             uint8 input
=============  ======================  =======================
``.png``       8-bit, round(v*255)     8-bit as is
``.tif/.tiff`` 16-bit, round(v*65535)  8-bit as is
``.exr``       32-bit float            32-bit float, v/255
=============  ======================  =======================

Float input to the 8/16-bit formats is clipped to [0, 1] first (NaN -> 0).
Writes are atomic: the image goes to a hidden temporary file in the target
folder, which is then renamed onto the target with ``os.replace``; if
anything fails the temporary file is removed and an existing target is left
untouched.
"""

from __future__ import annotations

import contextlib
import os
import stat
import sys
import tempfile
import time
from collections.abc import Iterable, Sequence

import numpy as np
import OpenImageIO as oiio

from ssao.errors import UserError

__all__ = [
    "SUPPORTED_EXTENSIONS",
    "read_image",
    "read_image_with_channels",
    "write_image",
    "write_images",
    "encode_image",
    "write_files",
    "png_pixels",
    "check_output_path",
    "check_folder_creatable",
    "atomic_write",
    "write_text",
]

#: Extensions ``write_image`` can produce (lower case; matching is
#: case-insensitive).
SUPPORTED_EXTENSIONS: tuple[str, ...] = (".png", ".exr", ".tif", ".tiff")

_DEFAULT_CHANNEL_NAMES = {
    1: ("Y",),
    2: ("Y", "A"),
    3: ("R", "G", "B"),
    4: ("R", "G", "B", "A"),
}


def _oiio_error(obj=None) -> str:
    """Fetch (and clear) the pending OIIO error message, as one line."""
    msg = ""
    if obj is not None:
        try:
            msg = obj.geterror()
        except Exception:  # pragma: no cover - defensive
            msg = ""
    glob = oiio.geterror()
    msg = " ".join((msg or glob).split()) or "unknown OpenImageIO error"
    if len(msg) > 200:
        msg = msg[:197].rstrip() + "..."
    return msg


def _extension(path: str) -> str:
    return os.path.splitext(path)[1].lower()


# --------------------------------------------------------------------------
# reading
# --------------------------------------------------------------------------


@contextlib.contextmanager
def _native_stderr_held():
    """Hold back what C libraries print to fd 2 (libpng does on corrupt files).

    Yields a one-element list; set its item to True to drop the captured
    text (the failure is reported through UserError instead), otherwise it
    is replayed to stderr afterwards.
    """
    drop = [False]
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, AttributeError, ValueError):
        yield drop
        return
    with tempfile.TemporaryFile() as buf:
        os.dup2(buf.fileno(), 2)
        try:
            yield drop
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            if not drop[0]:
                buf.seek(0)
                held = buf.read()
                if held:
                    try:
                        sys.stderr.flush()
                        os.write(2, held)
                    except OSError:  # pragma: no cover - stderr gone
                        pass


def read_image_with_channels(path) -> tuple[np.ndarray, tuple[str, ...]]:
    """Read the first subimage of ``path``.

    Returns ``(pixels, channel_names)``: pixels is float32 ``H x W x C``
    (C >= 1, row 0 = top), channel_names the names stored in the file.
    Raises UserError for a missing, unreadable or unsupported file.
    """
    path = os.fspath(path)
    if not os.path.exists(path):
        raise UserError(f"no such image file: {path}")
    if os.path.isdir(path):
        raise UserError(f"not an image file (it is a folder): {path}")
    with _native_stderr_held() as drop:
        try:
            return _read(path)
        except UserError:
            drop[0] = True
            raise


def _read(path: str) -> tuple[np.ndarray, tuple[str, ...]]:
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)
    inp = oiio.ImageInput.open(path, config)
    if inp is None:
        raise UserError(f"cannot read image {path}: {_oiio_error()}")
    try:
        spec = inp.spec()
        if spec.deep:
            raise UserError(f"cannot read image {path}: deep images are not supported")
        if spec.depth > 1:
            raise UserError(f"cannot read image {path}: volume images are not supported")
        if spec.nchannels < 1 or spec.width < 1 or spec.height < 1:
            raise UserError(f"cannot read image {path}: image is empty")
        pixels = inp.read_image(0, 0, 0, spec.nchannels, "float")
        if pixels is None:
            raise UserError(f"cannot read image {path}: {_oiio_error(inp)}")
        names = tuple(spec.channelnames)
    finally:
        inp.close()
    pixels = np.asarray(pixels, dtype=np.float32)
    pixels = pixels.reshape(spec.height, spec.width, spec.nchannels)
    return np.ascontiguousarray(pixels), names


def read_image(path) -> np.ndarray:
    """Read ``path`` as a float32 ``H x W x C`` array (row 0 = top).

    Raises UserError (one-line message) for a missing, unreadable or
    unsupported file.
    """
    return read_image_with_channels(path)[0]


# --------------------------------------------------------------------------
# writing
# --------------------------------------------------------------------------


def _check_extension(path: str) -> str:
    ext = _extension(path)
    if ext not in SUPPORTED_EXTENSIONS:
        shown = ext or "(none)"
        raise UserError(
            f"unsupported output image format {shown!s} for {path} "
            f"(use one of: {', '.join(SUPPORTED_EXTENSIONS)})"
        )
    return ext


def check_folder_creatable(folder) -> None:
    """UserError unless `folder` exists or os.makedirs could make it: its nearest existing
    ancestor is a writable folder. Checks only; makes nothing."""
    folder = os.path.abspath(os.fspath(folder))
    above = folder
    while not os.path.exists(above):
        above = os.path.dirname(above)
    if not os.path.isdir(above):
        raise UserError(f"cannot make folder {folder}: {above} is not a folder")
    if above != folder and not os.access(above, os.W_OK | os.X_OK):
        raise UserError(f"cannot make folder {folder}: {above} is not writable")


def _inside(path: str, root) -> bool:
    root = os.path.abspath(os.fspath(root))
    return path == root or path.startswith(root.rstrip(os.sep) + os.sep)


def _check_folder(path: str, creatable_under=None) -> str:
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        if creatable_under is None or not _inside(folder, creatable_under):
            raise UserError(f"output folder does not exist: {folder}")
        check_folder_creatable(folder)  # the caller makes it once every check has passed
    if os.path.isdir(path):
        raise UserError(f"output path is a folder, not a file: {path}")
    return folder


def _same_file(a: str, b: str) -> bool:
    try:
        if os.path.exists(a) and os.path.exists(b):
            return os.path.samefile(a, b)
    except OSError:
        pass
    return os.path.realpath(a) == os.path.realpath(b)


def check_output_path(path, *, inputs: Iterable = (), creatable_under=None) -> None:
    """Validate an output image path cheaply, before any work is done.

    Checks that the extension is one of SUPPORTED_EXTENSIONS, that the
    parent folder exists, that ``path`` is not a folder and that it is not
    the same file as any of ``inputs``.  Raises UserError.  A parent folder
    inside ``creatable_under`` may be missing where it can be made (the
    caller makes it later: nothing is made here).
    """
    path = os.fspath(path)
    _check_extension(path)
    _check_folder(path, creatable_under)
    for inp in inputs:
        inp = os.fspath(inp)
        if _same_file(path, inp):
            raise UserError(f"output {path} would overwrite input {inp}")


def check_output_paths(paths, *, inputs: Iterable = (), creatable_under=None) -> None:
    """check_output_path for each of several outputs, which must also be distinct files."""
    seen = set()
    for path in paths:
        check_output_path(path, inputs=inputs, creatable_under=creatable_under)
        key = os.path.realpath(os.fspath(path))
        if key in seen:
            raise UserError(f"the same path is given for two outputs: {path}")
        seen.add(key)


def _prepare_pixels(array: np.ndarray, ext: str) -> tuple[np.ndarray, str]:
    """Convert ``array`` to the pixel data and OIIO type written for ``ext``."""
    arr = np.asarray(array)
    if arr.ndim == 2:
        arr = arr[:, :, np.newaxis]
    if arr.ndim != 3 or arr.shape[0] < 1 or arr.shape[1] < 1 or arr.shape[2] < 1:
        raise ValueError(f"image array must be HxW or HxWxC with C >= 1, got shape {np.shape(array)}")
    if arr.dtype == np.uint8:
        if ext == ".exr":
            return (arr.astype(np.float32) / np.float32(255.0)), "float"
        return arr, "uint8"
    if not np.issubdtype(arr.dtype, np.floating):
        raise TypeError(f"image array must be float or uint8, got {arr.dtype}")
    if ext == ".exr":
        return arr.astype(np.float32), "float"
    scale, dtype, oiio_type = {
        ".png": (255.0, np.uint8, "uint8"),
        ".tif": (65535.0, np.uint16, "uint16"),
        ".tiff": (65535.0, np.uint16, "uint16"),
    }[ext]
    # In place on one float64 copy (a 1600x1200 RGB PNG: 20 ms, was 340 ms with temporaries):
    # clip to [0, 1] (+-inf to 1 / 0), scale, round; NaN becomes 0.
    values = arr.astype(np.float64)
    np.clip(values, 0.0, 1.0, out=values)
    values *= scale
    np.rint(values, out=values)
    values[np.isnan(values)] = 0.0
    return values.astype(dtype), oiio_type


def png_pixels(array: np.ndarray) -> np.ndarray:
    """The 8-bit pixels ``write_image`` puts in a PNG for ``array`` (HxWxC uint8; a 2-D
    array gets C = 1): what a viewer shows of the file."""
    return _prepare_pixels(array, ".png")[0]


def _temp_path(folder: str, name: str, ext: str) -> str:
    """Reserve a fresh hidden temp file next to the target (O_EXCL)."""
    for _ in range(100):
        tmp = os.path.join(folder, f".{name}.{os.urandom(6).hex()}.tmp{ext}")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        except OSError as exc:
            raise UserError(f"cannot write image into {folder}: {exc.strerror}") from None
        os.close(fd)
        return tmp
    raise UserError(f"cannot create a temporary file in {folder}")  # pragma: no cover


def _source_date(path: str, epoch: str | None = None) -> str | None:
    """OpenImageIO stamps EXR and TIFF files with the time they are written, so two writes of
    the same pixels differ in a few header bytes. SOURCE_DATE_EPOCH (the reproducible-builds
    convention, seconds since 1970; `epoch` when given) fixes that stamp: then the files are
    byte-identical."""
    epoch = epoch or os.environ.get("SOURCE_DATE_EPOCH")
    if not epoch or _extension(path) not in (".exr", ".tif", ".tiff"):
        return None
    try:
        return time.strftime("%Y:%m:%d %H:%M:%S", time.gmtime(int(epoch)))
    except (ValueError, OverflowError, OSError):
        return None


# libpng's "up" row filter alone at zlib level 4, instead of its default (every filter tried on
# every row, level 6): on ssao's renders 1600x1200, 3 to 4x faster to write and 5 to 7 %
# smaller (BENCHMARKS.md, issue 21: the PNG). The pixels are the same, of course.
PNG_ATTRIBUTES = {"png:filter": 0x20, "png:compressionLevel": 4}  # PNG_FILTER_UP


def _write_oiio(tmp: str, pixels: np.ndarray, oiio_type: str, names: Sequence[str], target: str,
                epoch: str | None = None) -> None:
    height, width, nchannels = pixels.shape
    spec = oiio.ImageSpec(width, height, nchannels, oiio_type)
    spec.channelnames = tuple(names)
    spec.alpha_channel = next((i for i, n in enumerate(names) if n in ("A", "alpha", "Alpha")), -1)
    spec.attribute("oiio:UnassociatedAlpha", 1)
    if oiio_type == "float":
        spec.attribute("compression", "zip")
    if _extension(tmp) == ".png":
        for name, value in PNG_ATTRIBUTES.items():
            spec.attribute(name, value)
    stamp = _source_date(tmp, epoch)
    if stamp:
        spec.attribute("DateTime", stamp)
    out = oiio.ImageOutput.create(tmp)
    if out is None:
        raise UserError(f"cannot write image {target}: {_oiio_error()}")
    try:
        if not out.open(tmp, spec):
            raise UserError(f"cannot write image {target}: {_oiio_error(out)}")
        ok = out.write_image(np.ascontiguousarray(pixels))
        ok = out.close() and ok
        if not ok:
            raise UserError(f"cannot write image {target}: {_oiio_error(out)}")
    finally:
        # close() is idempotent in OIIO; make sure the file handle is released
        try:
            out.close()
        except Exception:  # pragma: no cover - defensive
            pass


def _channel_names(pixels: np.ndarray, channel_names: Sequence[str] | None) -> tuple[str, ...]:
    nchannels = pixels.shape[2]
    if channel_names is None:
        return _DEFAULT_CHANNEL_NAMES.get(nchannels) or tuple(f"channel{i}" for i in range(nchannels))
    names = tuple(str(n) for n in channel_names)
    if len(names) != nchannels:
        raise ValueError(f"{len(names)} channel names given for a {nchannels}-channel image")
    return names


def _stage(path: str, array, channel_names: Sequence[str] | None) -> str:
    """Write ``array`` to a fresh temp file beside ``path`` (fsynced); returns the temp path."""
    ext = _check_extension(path)
    _check_folder(path)
    pixels, oiio_type = _prepare_pixels(array, ext)
    names = _channel_names(pixels, channel_names)
    return _staged(path, ext, lambda tmp: _write_oiio(tmp, pixels, oiio_type, names, path))


def _stage_bytes(path: str, data: bytes) -> str:
    """Like _stage, for an image already encoded (by encode_image)."""
    ext = _check_extension(path)
    _check_folder(path)

    def fill(tmp):
        with open(tmp, "wb") as fh:
            fh.write(data)

    return _staged(path, ext, fill)


def _staged(path: str, ext: str, fill) -> str:
    """A temp file beside ``path`` filled by ``fill(tmp)``, with ``path``'s mode, fsynced."""
    tmp = _temp_path(os.path.dirname(os.path.abspath(path)), os.path.basename(path), ext)
    try:
        fill(tmp)
        try:
            mode = stat.S_IMODE(os.stat(path).st_mode)
        except OSError:
            mode = None
        if mode is not None:
            os.chmod(tmp, mode)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except BaseException:
        _unlink_quietly(tmp)
        raise
    return tmp


def encode_image(path, array, *, channel_names: Sequence[str] | None = None, epoch: str | None = None) -> bytes:
    """The bytes ``write_image(path, array)`` would write, without touching ``path`` (only its
    extension counts). `ssao batch` workers encode; the client writes them with write_files.
    ``epoch``: a SOURCE_DATE_EPOCH to use instead of this process's (a Dask client's)."""
    path = os.fspath(path)
    ext = _check_extension(path)
    pixels, oiio_type = _prepare_pixels(array, ext)
    names = _channel_names(pixels, channel_names)
    tmp = _temp_path(tempfile.gettempdir(), "ssao-encode", ext)
    try:
        _write_oiio(tmp, pixels, oiio_type, names, path, epoch)
        with open(tmp, "rb") as fh:
            return fh.read()
    finally:
        _unlink_quietly(tmp)


def _unlink_quietly(path: str) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def atomic_write(path, write) -> None:
    """Write any file atomically: ``write(tmp)`` fills a reserved temp file beside ``path``,
    which is then renamed onto it; on any failure the temp file is removed and an existing
    ``path`` is left untouched."""
    path = os.fspath(path)
    folder = _check_folder(path)
    tmp = _temp_path(folder, os.path.basename(path), os.path.splitext(path)[1])
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        _unlink_quietly(tmp)
        raise


def write_text(path, text: str) -> None:
    """A text file (markdown, JSON), written atomically."""
    def write(tmp):
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)

    atomic_write(path, write)


def write_images(items, *, channel_names: Sequence[str] | None = None) -> None:
    """Write several images as one step: every image goes to its temp file first, and only
    when all succeeded are they renamed onto their targets. A failure leaves every existing
    target untouched and no temp file behind. ``items``: (path, array) pairs."""
    _commit(items, lambda path, array: _stage(path, array, channel_names))


def write_files(items) -> None:
    """write_images for images already encoded by encode_image: (path, bytes) pairs, all
    written or none."""
    _commit(items, _stage_bytes)


def _commit(items, stage) -> None:
    staged: list[tuple[str, str]] = []
    try:
        for path, data in items:
            path = os.fspath(path)
            staged.append((stage(path, data), path))
        for i, (tmp, path) in enumerate(staged):
            try:
                os.replace(tmp, path)
            except OSError as exc:
                raise UserError(f"cannot write image {path}: {exc.strerror}") from None
            staged[i] = ("", path)
    except BaseException:
        for tmp, _ in staged:
            if tmp:
                _unlink_quietly(tmp)
        raise


def write_image(path, array, *, channel_names: Sequence[str] | None = None) -> None:
    """Write ``array`` to ``path`` atomically; the format follows the extension.

    ``array`` is HxW or HxWxC, float (values in [0, 1] for PNG/TIFF) or
    uint8.  ``channel_names`` defaults to Y / YA / RGB / RGBA by channel
    count.  Raises UserError for an unsupported extension, a missing output
    folder or a failed write (an existing ``path`` is then left untouched),
    ValueError/TypeError for a badly shaped or typed array.
    """
    write_images([(path, array)], channel_names=channel_names)
