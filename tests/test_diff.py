"""Tests for ssao.images.imagediff and the `ssao diff` command; no GL needed."""

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from ssao.images import imagediff, io as images
from ssao.images.imagediff import Verdict

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def base():
    return np.random.default_rng(7).random((10, 10, 3)).astype(np.float32)


# -- imagediff (pure) ------------------------------------------------------------


def test_identical_passes_with_zero_error(base):
    r = imagediff.compare(base, base.copy())
    assert r.verdict is Verdict.PASS and r.identical
    assert r.mean_error == r.rms_error == r.max_error == 0.0
    assert r.psnr == math.inf
    assert r.n_warn == r.n_fail == 0


def test_single_perturbed_value(base):
    b = base.copy()
    b[3, 6, 2] += 0.25
    r = imagediff.compare(base, b)
    assert r.verdict is Verdict.FAIL
    assert (r.max_x, r.max_y, r.max_c) == (6, 3, 2)
    err = abs(float(b[3, 6, 2]) - float(base[3, 6, 2]))
    assert r.max_error == pytest.approx(err)
    assert r.mean_error == pytest.approx(err / 300)
    assert r.rms_error == pytest.approx(math.sqrt(err * err / 300))
    assert r.psnr == pytest.approx(20 * math.log10(1 / r.rms_error))
    assert (r.n_warn, r.n_fail) == (1, 1)
    assert r.percent_fail == pytest.approx(1.0)


def test_warn_band(base):
    b = base + np.float32(0.05)
    assert imagediff.compare(base, b, warn=0.01, fail=0.1).verdict is Verdict.WARN
    assert imagediff.compare(base, b, warn=0.1, fail=0.2).verdict is Verdict.PASS
    assert imagediff.compare(base, b, warn=0.01, fail=0.02).verdict is Verdict.FAIL


def test_failpercent_is_a_strict_bound(base):
    b = base.copy()
    b[0, 0, 0] += 0.5  # 1 of 100 pixels fails: exactly 1%
    assert imagediff.compare(base, b, failpercent=0.5).verdict is Verdict.FAIL
    r = imagediff.compare(base, b, failpercent=1.0)
    assert r.verdict is Verdict.WARN  # warnpercent is still 0
    r = imagediff.compare(base, b, failpercent=1.0, warnpercent=1.0)
    assert r.verdict is Verdict.PASS


def test_hardfail_and_hardwarn(base):
    b = base.copy()
    b[5, 5, 1] += 0.3
    loose = dict(failpercent=100, warnpercent=100)
    assert imagediff.compare(base, b, **loose).verdict is Verdict.PASS
    assert imagediff.compare(base, b, hardfail=0.2, **loose).verdict is Verdict.FAIL
    assert imagediff.compare(base, b, hardfail=0.4, **loose).verdict is Verdict.PASS
    assert imagediff.compare(base, b, hardwarn=0.2, **loose).verdict is Verdict.WARN


def test_threshold_is_exclusive_and_float32(base):
    b = base.copy()
    b[0, 0, 0] = base[0, 0, 0] + np.float32(2.0**-10)
    err = float(b[0, 0, 0]) - float(base[0, 0, 0])
    assert imagediff.compare(base, b, fail=err, warn=err).verdict is Verdict.PASS
    assert imagediff.compare(base, b, fail=err * 0.99, warn=err).verdict is Verdict.FAIL


def test_non_finite_values():
    a = np.array([[[np.nan, np.inf, 0.5]]], dtype=np.float32)
    assert imagediff.compare(a, a.copy()).verdict is Verdict.PASS
    b = a.copy()
    b[0, 0, 0] = 0.0
    r = imagediff.compare(a, b, failpercent=0, hardfail=math.inf)
    assert r.verdict is Verdict.FAIL and r.max_error == math.inf
    assert (r.max_c, r.nonfinite, r.n_fail) == (0, 1, 1)
    assert math.isfinite(r.mean_error)
    c = a.copy()
    c[0, 0, 1] = -np.inf
    assert imagediff.compare(a, c).verdict is Verdict.FAIL


def test_thresholds_validated(base):
    with pytest.raises(ValueError):
        imagediff.compare(base, base, fail=-1)
    with pytest.raises(ValueError):
        imagediff.compare(base, base, warn=float("nan"))


def test_matches_oiio_compare():
    rng = np.random.default_rng(11)
    a = rng.random((24, 17, 3)).astype(np.float32)
    b = a + (rng.normal(0, 0.01, a.shape) * (rng.random(a.shape) < 0.3)).astype(np.float32)
    b = np.clip(b, 0, 1).astype(np.float32)
    fail, warn = 0.01, 0.002
    ours = imagediff.compare(a, b, fail=fail, warn=warn)
    ref = oiio.ImageBufAlgo.compare(oiio.ImageBuf(a), oiio.ImageBuf(b), fail, warn)
    # (ref.error is set whenever nfail > 0: compare_ reports "no failures" as success)
    assert (ours.n_fail, ours.n_warn) == (ref.nfail, ref.nwarn)
    assert (ours.max_x, ours.max_y, ours.max_c) == (ref.maxx, ref.maxy, ref.maxc)
    assert ours.max_error == pytest.approx(ref.maxerror, rel=1e-9)
    assert ours.mean_error == pytest.approx(ref.meanerror, rel=1e-9)
    assert ours.rms_error == pytest.approx(ref.rms_error, rel=1e-9)
    assert ours.psnr == pytest.approx(ref.PSNR, rel=1e-9)


def test_align_channels(base):
    rgba = np.dstack([base, np.ones(base.shape[:2], np.float32)])
    a, b, note = imagediff.align_channels(base, rgba, ("R", "G", "B"), ("R", "G", "B", "A"))
    assert a.shape == b.shape == (10, 10, 3) and "alpha" in note and "B" in note
    a, b, note = imagediff.align_channels(rgba, base)
    assert b.shape == a.shape and "A" in note
    a, b, note = imagediff.align_channels(base, base)
    assert note is None
    with pytest.raises(imagediff.ImageMismatch, match="channel"):
        imagediff.align_channels(base, base[:, :, :1])
    with pytest.raises(imagediff.ImageMismatch, match="channel"):
        imagediff.align_channels(base, rgba, None, ("R", "G", "B", "Z"))
    with pytest.raises(imagediff.ImageMismatch, match="size"):
        imagediff.align_channels(base, base[:5])
    with pytest.raises(imagediff.ImageMismatch):
        imagediff.compare(base, rgba)


def test_diff_image(base):
    b = base.copy()
    b[1, 2, 0] += 0.01
    b[4, 4, 1] += 0.5
    d = imagediff.diff_image(base, b)
    assert d.dtype == np.float32 and d.shape == base.shape
    assert d[1, 2, 0] == pytest.approx(0.1, abs=1e-5)
    assert d[4, 4, 1] == 1.0  # clipped
    assert d.sum() == pytest.approx(1.1, abs=1e-5)
    assert imagediff.diff_image(base, b, scale=1)[4, 4, 1] == pytest.approx(0.5, abs=1e-6)
    nan = np.full((1, 1, 1), np.nan, np.float32)
    assert imagediff.diff_image(nan, nan)[0, 0, 0] == 0.0
    assert imagediff.diff_image(nan, np.zeros_like(nan))[0, 0, 0] == 1.0
    with pytest.raises(ValueError):
        imagediff.diff_image(base, b, scale=0)


# -- the `ssao diff` command -------------------------------------------------------


def _parser():
    from ssao.cli import diff_cmd

    parser = argparse.ArgumentParser(prog="ssao")
    diff_cmd.register(parser.add_subparsers())
    return parser


def run_cli(capsys, *argv):
    """Run `ssao diff ARGV` in-process; returns (exit code, stdout, stderr)."""
    capsys.readouterr()
    try:
        args = _parser().parse_args(["diff", *map(str, argv)])
        code = args.func(args)
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def files(tmp_path, base):
    b = base.copy()
    b[2, 3, 1] += 0.2 if b[2, 3, 1] < 0.8 else -0.2
    warnish = np.clip(base + np.float32(0.01), 0, 1)
    paths = {
        "a": tmp_path / "a.exr",
        "a2": tmp_path / "a2.exr",
        "b": tmp_path / "b.exr",
        "warn": tmp_path / "warn.exr",
        "rgba": tmp_path / "rgba.exr",
        "small": tmp_path / "small.exr",
        "gray": tmp_path / "gray.exr",
    }
    images.write_image(paths["a"], base)
    images.write_image(paths["a2"], base)
    images.write_image(paths["b"], b)
    images.write_image(paths["warn"], warnish)
    images.write_image(paths["rgba"], np.dstack([base, np.ones((10, 10), np.float32)]))
    images.write_image(paths["small"], base[:5])
    images.write_image(paths["gray"], base[:, :, 0])
    return paths


def _assert_one_error_line(code, out, err):
    assert code == 3
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err


def test_cli_identical_exit_0(capsys, files):
    code, out, err = run_cli(capsys, files["a"], files["a2"])
    assert code == 0 and err == ""
    assert "Mean error = 0" in out and "RMS error" in out and "Peak SNR" in out
    assert out.strip().splitlines()[-1].startswith("PASS")


def test_cli_perturbed_exit_2(capsys, files):
    code, out, err = run_cli(capsys, files["a"], files["b"])
    assert code == 2
    assert "Max error" in out and "@ (3, 2, G)" in out
    assert out.strip().splitlines()[-1].startswith("FAIL")


def test_cli_warn_band_exit_1(capsys, files):
    code, out, _ = run_cli(capsys, files["a"], files["warn"], "--warn", "0.005", "--fail", "0.02")
    assert code == 1
    assert out.strip().splitlines()[-1].startswith("WARN")


def test_cli_failpercent_and_hardfail(capsys, files):
    # one pixel of 100 differs by 0.2
    assert run_cli(capsys, files["a"], files["b"], "--failpercent", "1", "--warnpercent", "1")[0] == 0
    assert run_cli(capsys, files["a"], files["b"], "--failpercent", "0.5")[0] == 2
    code = run_cli(capsys, files["a"], files["b"], "--failpercent", "1", "--warnpercent", "1",
                   "--hardfail", "0.1")[0]
    assert code == 2


def test_cli_warnpercent_and_hardwarn(capsys, files):
    # one pixel of 100 differs by 0.2: past --warn on 1 % of the pixels
    loose = ("--fail", "0.5", "--failpercent", "100")
    assert run_cli(capsys, files["a"], files["b"], *loose, "--warnpercent", "1")[0] == 0
    assert run_cli(capsys, files["a"], files["b"], *loose, "--warnpercent", "0.5")[0] == 1
    assert run_cli(capsys, files["a"], files["b"], *loose, "--warnpercent", "1", "--hardwarn", "0.1")[0] == 1
    code, out, _ = run_cli(capsys, files["a"], files["b"], *loose, "--warnpercent", "1", "--hardwarn", "0.3")
    assert code == 0 and out.strip().splitlines()[-1].startswith("PASS")
    code, out, _ = run_cli(capsys, files["a"], files["b"], *loose, "--warnpercent", "1", "--hardwarn", "0.1")
    assert out.strip().splitlines()[-1] == "WARN: max error 0.2 over hardwarn 0.1"


def test_cli_rgb_vs_rgba_ignores_alpha(capsys, files):
    code, out, _ = run_cli(capsys, files["a"], files["rgba"])
    assert code == 0 and "alpha channel of B ignored" in out


def test_cli_size_mismatch_exit_3(capsys, files):
    code, out, err = run_cli(capsys, files["a"], files["small"])
    _assert_one_error_line(code, out, err)
    assert "size" in err


def test_cli_channel_mismatch_exit_3(capsys, files):
    _assert_one_error_line(*run_cli(capsys, files["a"], files["gray"]))


def test_cli_missing_and_unreadable_exit_3(capsys, files, tmp_path):
    code, out, err = run_cli(capsys, files["a"], tmp_path / "missing.png")
    _assert_one_error_line(code, out, err)
    assert "missing.png" in err
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"nope")
    _assert_one_error_line(*run_cli(capsys, junk, files["a"]))
    _assert_one_error_line(*run_cli(capsys, files["a"], files["a"], "--json", "--diff-image",
                                    tmp_path / "nodir" / "d.png"))


def test_cli_usage_errors_exit_3(capsys, files):
    _assert_one_error_line(*run_cli(capsys, files["a"], files["b"], "--fail", "abc"))
    _assert_one_error_line(*run_cli(capsys, files["a"], files["b"], "--failpercent", "120"))
    _assert_one_error_line(*run_cli(capsys, files["a"], files["b"], "--scale", "0"))
    _assert_one_error_line(*run_cli(capsys, files["a"]))
    code, out, err = run_cli(capsys, files["a"], files["b"], "--bogus")
    _assert_one_error_line(code, out, err)
    assert "--bogus" in err


def test_cli_json(capsys, files):
    code, out, err = run_cli(capsys, files["a"], files["b"], "--json")
    assert code == 2 and err == ""
    data = json.loads(out)
    for key in ("verdict", "exit_code", "mean_error", "rms_error", "psnr", "max_error",
                "worst", "warn", "fail", "thresholds", "width", "height", "channels"):
        assert key in data
    assert data["verdict"] == "FAIL" and data["exit_code"] == 2
    assert data["worst"] == {"x": 3, "y": 2, "channel": 1, "channel_name": "G"}
    assert data["fail"]["pixels"] == 1 and data["fail"]["percent"] == pytest.approx(1.0)
    assert data["thresholds"]["hardfail"] is None

    code, out, _ = run_cli(capsys, files["a"], files["a2"], "--json")
    data = json.loads(out)
    assert code == 0 and data["verdict"] == "PASS"
    assert data["psnr"] is None and data["worst"] is None and data["max_error"] == 0


def test_cli_diff_image(capsys, files, tmp_path):
    out_png = tmp_path / "delta.png"
    code, out, _ = run_cli(capsys, files["a"], files["b"], "--diff-image", out_png, "--scale", "2")
    assert code == 2 and "delta.png" in out
    d = images.read_image(out_png)
    assert d.shape == (10, 10, 3)
    assert d[2, 3, 1] == pytest.approx(0.4, abs=1 / 255)
    d[2, 3, 1] = 0
    assert d.max() == 0
    assert [p.name for p in tmp_path.iterdir() if ".tmp" in p.name] == []


def test_cli_diff_image_must_not_overwrite_input(capsys, files):
    before = files["b"].read_bytes()
    _assert_one_error_line(*run_cli(capsys, files["a"], files["b"], "--diff-image", files["b"]))
    assert files["b"].read_bytes() == before


def test_register_contract():
    from ssao.cli import diff_cmd

    parser = _parser()
    args = parser.parse_args(["diff", "x.png", "y.png"])
    assert args.func is diff_cmd.run
    assert (args.fail, args.warn, args.failpercent, args.hardfail) == (1e-6, 1e-6, 0.0, math.inf)
    assert args.scale == 10.0 and args.json is False and args.diff_image is None
    sub = parser._subparsers._group_actions[0].choices["diff"]
    assert isinstance(sub.formatter_class, type)
    assert issubclass(sub.formatter_class, argparse.RawDescriptionHelpFormatter)
    help_text = sub.format_help()
    assert "exit codes" in help_text and "3  bad input" in help_text


def _entry_point_ready() -> bool:
    if not (REPO / "ssao" / "__main__.py").exists():
        return False
    try:
        from ssao.cli import main as cli_main

        cli_main.build_parser()
    except ImportError:  # sibling subcommands not written yet
        return False
    return True


@pytest.mark.skipif(not _entry_point_ready(), reason="`python -m ssao` not complete yet")
def test_cli_entry_point_subprocess(files):
    proc = subprocess.run(
        [sys.executable, "-m", "ssao", "diff", str(files["a"]), str(files["b"]), "--json"],
        capture_output=True, text=True, timeout=60, cwd=REPO,
    )
    assert proc.returncode == 2, proc.stderr
    assert json.loads(proc.stdout)["verdict"] == "FAIL"


def test_cli_truncated_png_prints_one_line(capfd, tmp_path, base):
    # libpng writes its own complaint to fd 2; it must not reach the user
    good = tmp_path / "good.png"
    images.write_image(good, base)
    data = good.read_bytes()
    bad = tmp_path / "truncated.png"
    bad.write_bytes(data[: len(data) // 2])
    code, out, err = run_cli(capfd, good, bad)
    _assert_one_error_line(code, out, err)
    assert "truncated.png" in err
