"""Every setting flag of `ssao render` (and so of batch jobs, view, watch...) reaches the
setting it names, with the value given; `ssao batch --list-keys` and `--scene-cache` do what
docs/batch.md says."""
from __future__ import annotations

import json

import pytest

from conftest import run_cli
from ssao.render.settings import FLAT_NAMES, RenderSettings, flat_value


def _render_parser():
    from ssao.cli.jobs import render_parser

    return render_parser()


def _setting_flags():
    """(dest, option string, action) of every render flag that sets a flat setting."""
    out = []
    for a in _render_parser()._actions:
        if a.dest in FLAT_NAMES and a.option_strings:
            out.append((a.dest, max(a.option_strings, key=len), a))
    return out


def _other_value(name, action, default):
    """A valid value for the flag, different from the default, as (argv tail, expected value)."""
    import argparse

    if isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction)):
        return [], action.const
    if action.choices:
        current = flat_value(default, name)
        choice = next(c for c in action.choices if str(c) != str(current) and c != "none" and c != "8")
        return [str(choice)], choice
    cur = flat_value(default, name)
    if isinstance(cur, str):  # a colour (--background)
        for v in ("white", "#336699", "transparent"):
            got = flat_value(default.with_overrides(**{name: v}), name)
            if got != cur:
                return [v], got
    for v in (3, 2, 5) if action.type is int or isinstance(cur, int) and not isinstance(cur, bool) else \
            (0.37, 1.37, 2.5, 37.0):
        try:
            s = default.with_overrides(**{name: v})
        except Exception:
            continue
        if flat_value(s, name) != cur:
            return [str(v)], v
    raise AssertionError(f"no test value for {name}")


@pytest.mark.parametrize("dest,flag,action", _setting_flags(), ids=lambda x: x if isinstance(x, str) else "")
def test_each_setting_flag_sets_its_setting(dest, flag, action):
    from ssao.cli.options import settings_from_args

    default = RenderSettings()
    tail, want = _other_value(dest, action, default)
    args = _render_parser().parse_args(["room", flag, *tail])
    got = settings_from_args(args)
    assert flat_value(got, dest) == want, (flag, tail, flat_value(got, dest))
    # and nothing else moved (but what the flag sets with it: directions/steps set the slice
    # engines' level, quality its engine's)
    others = {n for n in FLAT_NAMES if n not in (dest, "quality", "directions", "steps", "contrast", "width",
                                                 "height", "blur", "blur_radius", "blur_sharpness", "sample_power")}
    moved = {n for n in others if flat_value(got, n) != flat_value(default.with_overrides(size="1600x1200"), n)}
    assert not moved, (flag, moved)


def test_the_default_size_is_1600x1200_as_documented():
    from ssao.cli.options import settings_from_args

    assert settings_from_args(_render_parser().parse_args(["room"])).size == (1600, 1200)
    assert RenderSettings().size == (1600, 1200)


def test_batch_list_keys_prints_every_job_key_and_each_is_accepted(tmp_path):
    r = run_cli("batch", "--list-keys")
    assert r.returncode == 0, r.stderr
    keys = r.stdout.split()
    for k in ("scene", "output", "ao_out", "depth_out", "normal_out", "color_out", "bent_normal_out", "size",
              "orbit", "zoom", "translate", "fovy", "preset", "technique", "thickness_fraction", "guard_band"):
        assert k in keys, k
    assert "backend" not in keys and "glsl_dir" not in keys
    from ssao.cli.jobs import Schema

    schema = Schema.from_parser(_render_parser())
    assert keys == list(schema.keys())


def test_scene_cache_keeps_that_many_scenes_per_worker(tmp_path):
    """Each worker keeps its last --scene-cache scenes loaded: with 1, alternating two scenes
    reloads every time; with the default 4 the second round comes from the cache (load_s 0)."""
    jobs = tmp_path / "jobs.jsonl"
    jobs.write_text("".join(json.dumps({"scene": s, "size": "32x24", "output": f"{i}.png"}) + "\n"
                            for i, s in enumerate(["room", "spheres", "room", "spheres"])))
    for cache, want_cached in (("1", [False] * 4), (None, [False, False, True, True])):
        out = tmp_path / f"out{cache}"
        extra = ["--scene-cache", cache] if cache else []
        r = run_cli("batch", jobs, "--out", out, "--workers", "1", *extra)
        assert r.returncode == 0, r.stderr
        recs = sorted((json.loads(ln) for ln in (out / "manifest.jsonl").read_text().splitlines()),
                      key=lambda rec: rec["line"])
        assert [rec["timings"]["load_s"] == 0 for rec in recs] == want_cached, (cache, recs)
