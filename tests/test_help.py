"""The numbers and lists in `--help` texts and the docs are the code's: candidate counts, preset
names, quality levels, the commands that take --glsl-dir, each option's default."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from doc_blocks import all_parsers

ROOT = Path(__file__).resolve().parent.parent


def _parsers():
    from ssao.cli.main import build_parser

    return dict(all_parsers(build_parser()))


def _help(path: str) -> str:
    """`ssao ... --help` as printed, but on one line (argparse wraps at the terminal's width)."""
    return " ".join(_parsers()[path].format_help().split())


def _option(path: str, flag: str):
    return _parsers()[path]._option_string_actions[flag]


def test_every_help_default_is_the_options_default():
    """`(default: X)` in an option's help names the value argparse really uses, wherever the
    option has one of its own (render settings default to None so a preset can fill them; their
    help is made from the settings' dataclasses)."""
    import argparse

    wrong = []
    for path, parser in _parsers().items():
        for action in parser._actions:
            d = action.default
            if not action.help or d in (None, True, False, argparse.SUPPRESS) or isinstance(d, (list, tuple)):
                continue
            text = action.help % {"default": d, "prog": parser.prog} if "%(" in action.help else action.help
            m = re.search(r"\(default: ([^);,]*)", text)
            if not m:
                continue
            shown = m.group(1).split(" ")[0]
            ok = {str(d), f"{d:g}"} if isinstance(d, (int, float)) else {str(d)}
            if shown not in ok:
                wrong.append(f"{path} {action.option_strings}: help says {shown!r}, default is {d!r}")
    assert not wrong, "\n".join(wrong)


def test_compare_help_names_the_builtin_candidates():
    from ssao.evaluation.evaluate import builtin_candidates

    cands = builtin_candidates()
    text = _help("ssao compare")
    counts = {int(n) for n in re.findall(r"the (\d+) built-in candidates", text)}
    assert counts == {len(cands)}, text
    for c in cands:
        assert c.label in text


def test_bench_help_counts_its_configurations():
    from ssao.apps import bench

    configs = bench.configurations()
    whitepaper = [c for c in configs if not c.id.endswith("-fullblur")]
    text = _help("ssao bench")
    assert f"the whitepaper's {len(whitepaper)} configurations" in text, text
    assert f"{len(configs)} in all" in text and f"default: all {len(configs)}" in text, text


def test_preset_lists_are_the_bundled_presets():
    from ssao.render.settings import bundled_presets

    names = set(bundled_presets())
    for path in ("ssao render", "ssao view", "ssao compare", "ssao batch"):
        listed = re.search(r"bundled: ([^)]*)\)", _option(path, "--preset").help).group(1)
        assert set(listed.split(", ")) == names, (path, listed)
    readme = (ROOT / "README.md").read_text()
    row = next(line for line in readme.splitlines() if line.startswith("| `--preset FILE`"))
    assert set(re.findall(r"`([\w.-]+)`", row.split("Bundled:")[1])) == names, row


def test_quality_levels_are_the_settings():
    from ssao.render.settings import QUALITIES, SLICE_QUALITIES

    for path in ("ssao render", "ssao compare", "ssao tune"):
        assert set(_option(path, "--quality").choices) == set(QUALITIES) | set(SLICE_QUALITIES)
    levels = ", ".join(f"{d}x{s}" for d, s in SLICE_QUALITIES.values())
    readme = (ROOT / "README.md").read_text()
    assert f"`--quality {'|'.join(SLICE_QUALITIES)}` = {levels} slices x steps" in " ".join(readme.split())
    assert f"HBAO: {'|'.join(QUALITIES)}" in _help("ssao render")


def test_shader_dev_lists_the_commands_that_take_glsl_dir():
    takes = {path.split()[1] for path, p in _parsers().items()
             if "--glsl-dir" in p._option_string_actions and len(path.split()) == 2}
    text = " ".join((ROOT / "docs" / "shader-dev.md").read_text().split())
    listed = re.search(r"Every command that compiles shaders \(([^)]*)\) takes `--glsl-dir DIR`", text)
    assert listed, "docs/shader-dev.md: the sentence listing the commands that take --glsl-dir is gone"
    assert set(re.findall(r"`(\w+)`", listed.group(1))) == takes


def test_readme_scenes_comment_lists_the_bundled_scenes():
    from ssao.scene.scene import bundled_scenes

    readme = (ROOT / "README.md").read_text()
    comment = re.search(r"^ssao scenes +# (.*)$", readme, flags=re.M).group(1)
    assert comment.split(", ") == sorted(bundled_scenes()) or set(comment.split(", ")) == set(bundled_scenes())


@pytest.mark.parametrize("text, phrase", [
    ("SCENE-NAME", "a literal-looking default output name"),
    ("shaded green colour (default", "--diffuse's help: scenes with materials draw their own colours"),
    ("replace the four built-in", "compare's candidate count"),
])
def test_drifted_help_phrases_are_gone(text, phrase):
    """Texts that once drifted from the code (issue 25) are not written again by hand."""
    for path in _parsers():
        assert text not in _parsers()[path].format_help(), (path, phrase)
