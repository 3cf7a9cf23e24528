"""The defaults are the measured choice: ssao.render.settings' defaults are the preset that `ssao
tune` wrote against the ray-traced truth (docs/quality/tuned-default.toml, QUALITY.md's
"Defaults and why"), and the bundled presets that issue 18 names load and differ as stated."""
from __future__ import annotations

from pathlib import Path

import pytest

from ssao.render.settings import RenderSettings, apply_flat, flat_value, load_preset, whitepaper_settings

ROOT = Path(__file__).resolve().parents[1]
TUNED = ROOT / "docs" / "quality" / "tuned-default.toml"


@pytest.mark.parametrize("name,value", sorted(load_preset(str(TUNED)).items()))
def test_every_default_is_the_tuned_value(name, value):
    assert flat_value(RenderSettings(), name) == value


def test_the_tuned_file_says_how_it_was_made():
    head = TUNED.read_text().splitlines()[:5]
    assert head[0].startswith("# Written by `ssao tune --eval-set --size 640x480 --spp 1024")
    assert any(line.startswith("# Tuned: mean r ") for line in head)


def test_accurate_preset_is_the_tuned_bitmask_with_two_layers():
    s = apply_flat(RenderSettings(), load_preset("accurate"))
    assert s.ao.technique == "bitmask" and s.ao.depth_layers == 2
    assert s.gtao.level("bitmask") == (4, 28)
    assert s != RenderSettings()
    head = (ROOT / "ssao" / "render" / "presets" / "accurate.toml").read_text().splitlines()[0]
    assert head.startswith("# Written by `ssao tune --eval-set")


def test_whitepaper_preset_is_not_the_default():
    wp, d = whitepaper_settings(), RenderSettings()
    assert (wp.ao.technique, wp.blur.mode, wp.guard_band, wp.ao.sample_power) == ("hbao", "bilateral", 0.0, 1.0)
    assert (d.ao.technique, d.blur.mode) == ("bitmask", "detail")


def test_render_help_names_every_bundled_preset():
    """`ssao render --help` lists the bundled presets from the folder (it named only the four
    whitepaper tables' and left out whitepaper and accurate)."""
    import io
    from contextlib import redirect_stdout

    from ssao.cli.main import build_parser
    from ssao.render.settings import bundled_presets

    out = io.StringIO()
    with redirect_stdout(out), pytest.raises(SystemExit):
        build_parser().parse_args(["render", "--help"])
    text = " ".join(out.getvalue().split())
    assert {"whitepaper", "accurate"} <= set(bundled_presets())
    assert f"(bundled: {', '.join(bundled_presets())})" in text
