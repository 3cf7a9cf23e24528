"""make mutants' catalogue and runner (tests/mutants.py): enough mutants across every pass, and
a mutant whose snippet no longer matches its file is named, not skipped. (Whether today's
snippets match is `python tests/mutants.py check`, run by make mutants: a shader rewrite
re-points them there without failing make test.)"""
from __future__ import annotations

import shutil
from pathlib import Path

from mutant_catalogue import GLSL, PYTHON, UNIFORMS
from mutants import check

REPO = Path(__file__).resolve().parents[1]
FRAME_SHADERS = ("scene3d.frag", "scene3d.vert", "resolve.frag", "edges.frag", "thickness.frag", "hbao.frag",
                 "raymarch.frag", "gtao.frag", "bitmask.frag", "blur.frag", "composite.frag", "composite_half.comp")


def test_the_catalogue_covers_every_pass_and_what_users_see():
    files = {m.file for m in GLSL}
    for shader in FRAME_SHADERS:
        assert f"glsl/{shader}" in files, shader
    assert {"glsl/common/hbao_pattern.glsl", "glsl/common/slices.glsl", "glsl/common/upsample.glsl",
            "glsl/common/detail_weight.glsl", "glsl/common/view.glsl", "glsl/common/slab.glsl",
            "glsl/common/shading.glsl"} <= files
    assert len(GLSL) + len(UNIFORMS) >= 40 and len(PYTHON) >= 30
    ids = [m.id for m in GLSL + UNIFORMS + PYTHON]
    assert len(ids) == len(set(ids))
    assert all(m.old != m.new for m in GLSL + UNIFORMS + PYTHON)
    # the four survivors the issue names are in it
    named = {"aov-normal-png-offset-dropped", "aov-color-out-with-ao", "batch-worker-lp-threads-not-set",
             "diff-hardwarn-ignored"}
    assert named <= set(ids)
    assert all(m.tests and all((REPO / t).exists() for t in m.tests) for m in PYTHON)


def test_a_snippet_that_no_longer_matches_is_named(tmp_path):
    m = next(m for m in GLSL if m.file == "glsl/bitmask.frag")
    (tmp_path / "glsl").mkdir()
    shutil.copy(REPO / m.file, tmp_path / m.file)
    assert check([m], tmp_path) == []
    (tmp_path / m.file).write_text((REPO / m.file).read_text().replace(m.old, m.old.replace(" ", "  ", 1)))
    problems = check([m], tmp_path)
    assert len(problems) == 1 and problems[0].startswith(f"{m.id}: its snippet occurs 0 times in {m.file}")
    (tmp_path / m.file).write_text((REPO / m.file).read_text() + "\n" + m.old)
    assert "occurs 2 times" in check([m], tmp_path)[0]
