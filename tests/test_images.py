"""Tests for ssao.images.io (OpenImageIO-based image I/O); no GL needed."""

import os
import stat

import numpy as np
import OpenImageIO as oiio
import pytest

from ssao.images import io as images
from ssao.errors import UserError


@pytest.fixture
def rgb():
    return np.random.default_rng(42).random((9, 13, 3)).astype(np.float32)


def _file_format(path):
    inp = oiio.ImageInput.open(str(path))
    assert inp is not None, oiio.geterror()
    try:
        spec = inp.spec()
        return str(spec.format), tuple(spec.channelnames), spec.width, spec.height
    finally:
        inp.close()


def _leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if ".tmp" in p.name)


# -- round trips -------------------------------------------------------------


def _png_rows(path):
    """A PNG's filter byte of every row and its zlib stream's level field (FLEVEL)."""
    import struct
    import zlib

    data, pos, idat, width, channels = path.read_bytes(), 8, b"", 0, 0
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            width, channels = struct.unpack(">I", body[:4])[0], {0: 1, 2: 3, 4: 2, 6: 4}[body[9]]
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw = zlib.decompress(idat)
    stride = 1 + width * channels
    return {raw[i] for i in range(0, len(raw), stride)}, idat[1] >> 6


@pytest.mark.parametrize("channels", [1, 3, 4])
def test_png_rows_use_the_up_filter_at_a_fast_level(tmp_path, channels):
    # the writer's choice for speed (images.PNG_ATTRIBUTES): every row filtered "up" (2), zlib
    # level 4 (FLEVEL 1: "fast"); the pixels are as always
    img = np.random.default_rng(1).random((40, 50, channels)).astype(np.float32)
    path = tmp_path / "a.png"
    images.write_image(path, img[..., 0] if channels == 1 else img)
    assert _png_rows(path) == ({2}, 1)
    np.testing.assert_allclose(images.read_image(path).reshape(img.shape), np.round(img * 255) / 255, atol=1e-7)


def test_png_round_trip_is_8bit_rounded(tmp_path, rgb):
    path = tmp_path / "a.png"
    images.write_image(path, rgb)
    assert _file_format(path) == ("uint8", ("R", "G", "B"), 13, 9)
    back = images.read_image(path)
    assert back.dtype == np.float32 and back.shape == (9, 13, 3)
    expected = np.round(rgb.astype(np.float64) * 255) / 255
    np.testing.assert_allclose(back, expected, atol=1e-7)


def test_exr_round_trip_is_exact_float32(tmp_path, rgb):
    path = tmp_path / "a.exr"
    images.write_image(path, rgb * 7.5 - 2.0)  # HDR / negative values survive
    fmt, names, _, _ = _file_format(path)
    assert fmt == "float" and names == ("R", "G", "B")
    np.testing.assert_array_equal(images.read_image(path), rgb * 7.5 - 2.0)


@pytest.mark.parametrize("ext", [".tif", ".tiff"])
def test_tiff_round_trip_is_16bit(tmp_path, rgb, ext):
    path = tmp_path / f"a{ext}"
    images.write_image(path, rgb)
    assert _file_format(path)[0] == "uint16"
    expected = np.round(rgb.astype(np.float64) * 65535) / 65535
    np.testing.assert_allclose(images.read_image(path), expected, atol=1e-7)


@pytest.mark.parametrize("ext,fmt", [(".png", "uint8"), (".tif", "uint8"), (".exr", "float")])
def test_uint8_input(tmp_path, ext, fmt):
    data = np.arange(4 * 5 * 3, dtype=np.uint8).reshape(4, 5, 3) * 3
    path = tmp_path / f"u{ext}"
    images.write_image(path, data)
    assert _file_format(path)[0] == fmt
    np.testing.assert_allclose(images.read_image(path), data / 255.0, atol=1e-7)


def test_png_float_is_clipped_and_nan_is_zero(tmp_path):
    data = np.array([[-0.5, 0.0, 0.5, 1.0, 2.0, np.nan]], dtype=np.float32)
    path = tmp_path / "c.png"
    images.write_image(path, data)
    back = images.read_image(path)[0, :, 0]
    np.testing.assert_allclose(back, [0, 0, 128 / 255, 1, 1, 0], atol=1e-7)


def test_png_and_tiff_quantization_rounds_to_nearest_and_maps_infinities(tmp_path):
    data = np.array([[np.inf, -np.inf, 0.5 / 255, 0.49 / 255, 254.5 / 255, 1e-300]], dtype=np.float64)
    for ext, scale in ((".png", 255), (".tif", 65535)):
        path = tmp_path / f"q{ext}"
        images.write_image(path, data)
        back = np.rint(images.read_image(path)[0, :, 0] * scale)
        expect = np.rint(np.clip(np.nan_to_num(data[0]), 0, 1) * scale)
        np.testing.assert_array_equal(back, expect)
        assert back[0] == scale and back[1] == 0


def test_grayscale_and_channel_names(tmp_path, rgb):
    gray = rgb[:, :, 0]
    path = tmp_path / "g.exr"
    images.write_image(path, gray)
    back, names = images.read_image_with_channels(path)
    assert back.shape == (9, 13, 1) and names == ("Y",)
    np.testing.assert_array_equal(back[:, :, 0], gray)

    path2 = tmp_path / "n.exr"
    images.write_image(path2, rgb, channel_names=["ao", "bent.x", "bent.y"])
    assert images.read_image_with_channels(path2)[1] == ("ao", "bent.x", "bent.y")
    with pytest.raises(ValueError):
        images.write_image(tmp_path / "bad.exr", rgb, channel_names=["Y"])


def test_rgba_png_is_not_premultiplied(tmp_path):
    rng = np.random.default_rng(3)
    data = rng.random((6, 6, 4)).astype(np.float32)
    data[..., 3] = 0.25
    path = tmp_path / "rgba.png"
    images.write_image(path, data)
    back, names = images.read_image_with_channels(path)
    assert names == ("R", "G", "B", "A")
    np.testing.assert_allclose(back, np.round(data * 255) / 255, atol=1e-7)


def test_row_zero_is_top(tmp_path):
    data = np.zeros((4, 3), dtype=np.float32)
    data[0, :] = 1.0
    path = tmp_path / "top.png"
    images.write_image(path, data)
    buf = oiio.ImageBuf(str(path))
    assert buf.getpixel(0, 0)[0] == 1.0 and buf.getpixel(0, 3)[0] == 0.0
    assert images.read_image(path)[0, 0, 0] == 1.0


def test_bad_arrays(tmp_path):
    with pytest.raises(ValueError):
        images.write_image(tmp_path / "x.png", np.zeros((2, 2, 2, 2)))
    with pytest.raises(TypeError):
        images.write_image(tmp_path / "x.png", np.zeros((2, 2), dtype=np.int32))
    assert list(tmp_path.iterdir()) == []


# -- read errors -------------------------------------------------------------


def _one_line(exc_info):
    msg = str(exc_info.value)
    assert msg and "\n" not in msg
    return msg


def test_read_missing_file(tmp_path):
    with pytest.raises(UserError) as ei:
        images.read_image(tmp_path / "nope.png")
    assert "nope.png" in _one_line(ei)


def test_read_garbage_file(tmp_path):
    path = tmp_path / "junk.png"
    path.write_bytes(b"this is not a png")
    with pytest.raises(UserError) as ei:
        images.read_image(path)
    assert "junk.png" in _one_line(ei)


def test_read_unknown_format_and_folder(tmp_path):
    path = tmp_path / "notes.xyz"
    path.write_text("hello")
    with pytest.raises(UserError):
        images.read_image(path)
    with pytest.raises(UserError) as ei:
        images.read_image(tmp_path)
    _one_line(ei)


# -- write errors and atomicity -----------------------------------------------


def test_write_unsupported_extension(tmp_path, rgb):
    with pytest.raises(UserError) as ei:
        images.write_image(tmp_path / "a.jpg", rgb)
    assert ".jpg" in _one_line(ei)
    with pytest.raises(UserError):
        images.write_image(tmp_path / "noext", rgb)
    assert list(tmp_path.iterdir()) == []


def test_write_missing_folder(tmp_path, rgb):
    with pytest.raises(UserError) as ei:
        images.write_image(tmp_path / "missing" / "a.png", rgb)
    assert "missing" in _one_line(ei)


def test_uppercase_extension(tmp_path, rgb):
    path = tmp_path / "A.PNG"
    images.write_image(path, rgb)
    assert _file_format(path)[0] == "uint8"


def test_failed_write_leaves_existing_target_untouched(tmp_path, rgb, monkeypatch):
    target = tmp_path / "out.png"
    images.write_image(target, rgb)
    before = target.read_bytes()

    def broken(tmp, pixels, oiio_type, names, path):
        with open(tmp, "wb") as fh:  # partial garbage, then failure
            fh.write(b"\x89PNG half a file")
        raise UserError(f"cannot write image {path}: disk on fire")

    monkeypatch.setattr(images, "_write_oiio", broken)
    with pytest.raises(UserError, match="disk on fire"):
        images.write_image(target, rgb * 0.5)
    assert target.read_bytes() == before
    assert _leftovers(tmp_path) == []


def test_interrupted_write_cleans_up(tmp_path, rgb, monkeypatch):
    def interrupted(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(images, "_write_oiio", interrupted)
    with pytest.raises(KeyboardInterrupt):
        images.write_image(tmp_path / "new.exr", rgb)
    assert list(tmp_path.iterdir()) == []


def test_failed_rename_cleans_up(tmp_path, rgb, monkeypatch):
    target = tmp_path / "out.tif"
    target.write_bytes(b"old")

    def no_replace(src, dst):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(images.os, "replace", no_replace)
    with pytest.raises(UserError, match="Permission denied"):
        images.write_image(target, rgb)
    assert target.read_bytes() == b"old"
    assert _leftovers(tmp_path) == []


def test_temp_file_naming_and_overwrite(tmp_path, rgb, monkeypatch):
    target = tmp_path / "ao.png"
    target.write_bytes(b"old")
    os.chmod(target, 0o640)
    seen = []
    real_replace = os.replace

    def spy(src, dst):
        seen.append((os.path.basename(src), os.path.dirname(src)))
        real_replace(src, dst)

    monkeypatch.setattr(images.os, "replace", spy)
    images.write_image(target, rgb)
    (name, folder), = seen
    assert folder == str(tmp_path)
    assert name.startswith(".ao.png.") and name.endswith(".tmp.png")
    assert stat.S_IMODE(os.stat(target).st_mode) == 0o640
    assert images.read_image(target).shape == (9, 13, 3)
    assert _leftovers(tmp_path) == []


def test_write_onto_folder_fails(tmp_path, rgb):
    (tmp_path / "d.png").mkdir()
    with pytest.raises(UserError):
        images.write_image(tmp_path / "d.png", rgb)
    assert _leftovers(tmp_path) == []


# -- check_output_path ---------------------------------------------------------


def test_check_output_path(tmp_path):
    src = tmp_path / "in.png"
    src.write_bytes(b"x")
    images.check_output_path(tmp_path / "out.png", inputs=[src])
    images.check_output_path(tmp_path / "out.EXR")
    assert images.SUPPORTED_EXTENSIONS == (".png", ".exr", ".tif", ".tiff")
    for bad in (tmp_path / "out.jpg", tmp_path / "nodir" / "out.png", tmp_path):
        with pytest.raises(UserError):
            images.check_output_path(bad)
    with pytest.raises(UserError, match="overwrite"):
        images.check_output_path(src, inputs=[tmp_path / "other.png", src])


def test_check_output_path_same_file_other_spelling(tmp_path, monkeypatch):
    src = tmp_path / "in.png"
    src.write_bytes(b"x")
    link = tmp_path / "link.png"
    link.symlink_to(src)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(UserError):
        images.check_output_path("./in.png", inputs=[str(src)])
    with pytest.raises(UserError):
        images.check_output_path(link, inputs=["in.png"])
    # a not-yet-existing output can still collide with a not-yet-existing input
    with pytest.raises(UserError):
        images.check_output_path("new.png", inputs=[tmp_path / "new.png"])


def test_write_images_is_all_or_nothing(tmp_path):
    import numpy as np
    import pytest

    from ssao.images import io as images
    from ssao.errors import UserError

    first = tmp_path / "a.png"
    images.write_image(first, np.zeros((4, 4), np.float32))
    before = first.read_bytes()
    with pytest.raises(UserError):
        images.write_images([(first, np.ones((4, 4), np.float32)), (tmp_path / "missing" / "b.png", np.ones((4, 4)))])
    assert first.read_bytes() == before  # the first image was not replaced
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png"]  # and no temp file is left
    images.write_images([(first, np.ones((4, 4), np.float32)), (tmp_path / "b.exr", np.ones((4, 4), np.float32))])
    assert first.read_bytes() != before and (tmp_path / "b.exr").exists()


@pytest.mark.parametrize("ext", [".png", ".exr", ".tif"])
def test_encoded_images_written_later_are_the_files_write_image_makes(tmp_path, rgb, ext, monkeypatch):
    # ssao batch: a worker encodes, the client writes the bytes (all or nothing, like write_images)
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    images.write_image(tmp_path / f"direct{ext}", rgb)
    data = images.encode_image(f"anywhere/else{ext}", rgb)  # only the extension counts
    images.write_files([(tmp_path / f"later{ext}", data)])
    assert (tmp_path / f"later{ext}").read_bytes() == (tmp_path / f"direct{ext}").read_bytes()
    assert _leftovers(tmp_path) == []
    with pytest.raises(UserError):
        images.write_files([(tmp_path / f"later{ext}", b"new"), (tmp_path / "missing" / f"x{ext}", data)])
    assert (tmp_path / f"later{ext}").read_bytes() == data and _leftovers(tmp_path) == []


def test_source_date_epoch_makes_exr_and_tiff_byte_identical(tmp_path, rgb, monkeypatch):
    # OpenImageIO stamps EXR and TIFF with the write time; SOURCE_DATE_EPOCH fixes the stamp
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    for ext in (".exr", ".tif"):
        images.write_image(tmp_path / f"c{ext}", rgb)
        inp = oiio.ImageInput.open(str(tmp_path / f"c{ext}"))
        try:
            assert inp.spec().getattribute("DateTime") == "2023:11:14 22:13:20"
        finally:
            inp.close()
        assert images.encode_image(f"b{ext}", rgb) == (tmp_path / f"c{ext}").read_bytes()
    monkeypatch.delenv("SOURCE_DATE_EPOCH")
    png = images.encode_image("d.png", rgb)
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    assert images.encode_image("e.png", rgb) == png  # PNG carries no date either way
