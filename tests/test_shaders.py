"""Shader preprocessor on fixture files (no GL), and, with GL, compile errors mapped to
file:line in a temporary copy of glsl/ while the last good program keeps rendering."""
from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from ssao.render.shaders import ProgramSpec, ShaderSourceError, Source, default_glsl_dir, map_errors, preprocess

FIX = Path(__file__).parent / "fixtures" / "glsl_pre"


def effective_lines(src: Source):
    """(line number the driver sees, text) for each line of the output, honouring `#line N S`
    the way GLSL 4.50 does: the line after the directive is line N."""
    cur, out = 1, []
    for text in src.text.splitlines():
        m = re.fullmatch(r"#line (\d+) (\d+)", text)
        if m:
            cur = int(m.group(1))
            continue
        out.append((cur, text))
        cur += 1
    return out


# --- preprocessor, no GL --------------------------------------------------------------------
def test_nested_includes_expand_in_order_with_defines_after_version():
    src = preprocess(FIX / "main.frag", FIX, {"NUM_DIRECTIONS": 8, "QUALITY": 1})
    lines = src.text.splitlines()
    assert lines[0] == "#version 450 core"
    assert lines[1:3] == ["#define NUM_DIRECTIONS 8", "#define QUALITY 1"]
    body = src.text
    # inner (through outer, relative to lib/) and common/shared (through the root) both arrive,
    # each before the code that uses it.
    assert body.index("float inner_value()") < body.index("float outer_value()") < body.index("void main()")
    assert body.index("const float SHARED_SCALE") < body.index("float outer_value()")
    assert "#include" not in body
    names = [Path(f).as_posix() for f in src.files]
    assert [n.rsplit("glsl_pre/", 1)[1] for n in names] == [
        "main.frag", "lib/outer.glsl", "lib/inner.glsl", "common/shared.glsl"]


def test_every_output_line_maps_back_to_its_file_and_line():
    src = preprocess(FIX / "main.frag", FIX, {"A": 1})
    checked = 0
    for line_no, text in effective_lines(src):
        if not text or text.startswith("#define A"):
            continue  # injected defines; blank stand-ins for #pragma once
        name, local = src.resolve(0, line_no)
        assert Path(name).read_text().splitlines()[local - 1] == text, (name, local)
        checked += 1
    assert checked >= 15


def test_driver_messages_are_mapped_through_includes_whatever_source_number_is_reported():
    src = preprocess(FIX / "main.frag", FIX)
    # The driver-visible line of `return 0.25;` in lib/inner.glsl (its line 3).
    line_no = next(n for n, t in effective_lines(src) if t.strip() == "return 0.25;")
    for index in (0, 1, 2, 7):  # Mesa 22 often reports the source number of an earlier string
        msg = f"GLSL Compiler failed\n\nfragment_shader\n===============\n{index}:{line_no}(12): error: `x' undeclared\n"
        out = map_errors(msg, src)
        assert out.endswith("lib/inner.glsl:3: error: `x' undeclared"), out
        assert "fragment_shader" not in out and "===" not in out
    nv = map_errors(f"0({line_no}) : error C1008: undefined variable \"x\"", src)
    assert nv.endswith("lib/inner.glsl:3: error C1008: undefined variable \"x\"")
    amd = map_errors(f"ERROR: 0:{line_no}: 'x' : undeclared identifier", src)
    assert amd.endswith("lib/inner.glsl:3: error: 'x' : undeclared identifier")
    top = map_errors("0:6(5): error: boom", src)
    assert top.endswith("main.frag:6: error: boom")


def test_long_candidate_lists_are_shortened():
    src = preprocess(FIX / "main.frag", FIX)
    msg = "0:5(1): error: no matching function; candidates are:\n" + \
        "".join(f"0:5(1): error:    vec4 f{i}(int)\n" for i in range(30)) + "0:5(1): error: type mismatch\n"
    out = map_errors(msg, src).splitlines()
    assert len(out) == 5 and "28 more candidate(s)" in out[3] and out[4].endswith("error: type mismatch")


def test_pragma_once_expands_a_diamond_include_once():
    src = preprocess(FIX / "diamond.frag", FIX)
    assert src.text.count("const float SHARED_SCALE") == 1


def test_circular_include_is_a_clear_error():
    with pytest.raises(ShaderSourceError) as e:
        preprocess(FIX / "cycle.frag", FIX)
    msg = str(e.value)
    assert "circular #include" in msg
    # names where the cycle closes, and the whole chain
    assert re.search(r"lib/cycle_b\.glsl:3: circular #include: .*cycle\.frag -> .*cycle_a\.glsl -> "
                     r".*cycle_b\.glsl -> .*cycle_a\.glsl$", msg), msg


def test_missing_include_names_the_including_file_and_line():
    with pytest.raises(ShaderSourceError) as e:
        preprocess(FIX / "missing.frag", FIX)
    msg = str(e.value)
    assert re.search(r'missing\.frag:4: #include "common/nope\.glsl" not found', msg), msg


def test_malformed_include_and_missing_version_are_errors():
    with pytest.raises(ShaderSourceError, match=r"malformed\.frag:2: malformed #include"):
        preprocess(FIX / "malformed.frag", FIX)
    with pytest.raises(ShaderSourceError, match=r"noversion\.frag:1: no #version"):
        preprocess(FIX / "noversion.frag", FIX)
    with pytest.raises(ShaderSourceError, match="cannot read shader"):
        preprocess(FIX / "absent.frag", FIX)
    with pytest.raises(ShaderSourceError, match="bad define name"):
        preprocess(FIX / "main.frag", FIX, {"NOT A NAME": 1})


def test_bundled_shaders_all_preprocess():
    root = default_glsl_dir()
    for f in sorted(root.rglob("*")):
        if f.suffix in (".vert", ".frag", ".comp"):
            src = preprocess(f, root, {"X": 1})
            assert src.text.startswith("#version 450")


# --- with GL: a temporary copy of glsl/ -----------------------------------------------------
@pytest.fixture
def glsl_copy(tmp_path):
    dst = tmp_path / "glsl"
    shutil.copytree(default_glsl_dir(), dst)
    return dst


@pytest.fixture
def live(renderer, glsl_copy):
    """A second Renderer on the shared context, reading shaders from the copy."""
    from ssao.render.pipeline import Renderer

    r = Renderer(ctx=renderer.ctx, glsl_dir=glsl_copy)
    yield r
    r.release()


@pytest.fixture(scope="module")
def room():
    from ssao.render.pipeline import scene_camera
    from ssao.scene.scene import load_scene
    from ssao.render.settings import RenderSettings

    scene, cam = scene_camera(load_scene("room"))
    return scene, cam, RenderSettings(width=160, height=120)


def _edit(path: Path, old: str, new: str) -> int:
    """Replace `old` by `new` once; returns the 1-based line of the edit."""
    text = path.read_text()
    assert text.count(old) == 1, old
    path.write_text(text.replace(old, new))
    return text[:text.index(old)].count("\n") + 1


# technique (None: the default, the bitmask) -> its shader, an undeclared name put in (old, new,
# the name) and an edit that lightens the AO (old, new)
BREAKS = {
    None: ("bitmask.frag", ("vec3 V = view_vector(P);", "vec3 V = view_vector(PP);", "PP"),
           ("o_ao = vec2(clamp(1.0 - u_contrast * (1.0 - ao)",
            "o_ao = vec2(clamp(1.0 - 0.5 * u_contrast * (1.0 - ao)")),
    "hbao": ("hbao.frag", ("inversesqrt(1.0 + t * t)", "inversesqrt(1.0 + t * tt)", "tt"),
             ("o_ao = vec2(clamp(1.0 - ao * u_ao_scale_factor",
              "o_ao = vec2(clamp(1.0 - 0.5 * ao * u_ao_scale_factor")),
}


def _technique(s, technique):
    return s if technique is None else s.with_overrides(technique=technique)


@pytest.mark.parametrize("technique", list(BREAKS), ids=["default", "hbao"])
def test_broken_ao_shader_names_file_and_line_and_the_previous_program_still_renders(live, glsl_copy, room,
                                                                                      technique):
    scene, cam, s = room
    s = _technique(s, technique)
    name, (old, new, undeclared), (before, after) = BREAKS[technique]
    good = live.render(scene, cam, s)
    shader = glsl_copy / name
    original = shader.read_text()
    line = _edit(shader, old, new)
    errors = live.lib.reload()
    assert len(errors) == 1
    assert re.search(rf"(^|/)glsl/{re.escape(name)}:{line}: error: `{undeclared}' undeclared", errors[0]), errors[0]
    assert live.lib.last_error == errors[0]
    still = live.render(scene, cam, s)
    np.testing.assert_array_equal(still.color, good.color)  # the last good program, not a blank
    # The fix is picked up by the next reload + render.
    assert original.count(before) == 1
    shader.write_text(original.replace(before, after))
    assert live.lib.reload() == []
    assert [sp.fragment for sp in live.lib.reloaded] == [name]  # unchanged programs are kept
    fixed = live.render(scene, cam, s)
    assert fixed.ao.mean() > good.ao.mean() + 0.01


def test_error_in_an_included_file_names_that_file(live, glsl_copy, room):
    scene, cam, s = room
    live.render(scene, cam, s)
    line = _edit(glsl_copy / "common" / "view.glsl", "return texelFetch(depth_tex, p, 0).r;",
                 "return texelFetch(depth_tex, q, 0).r;")
    errors = live.lib.reload()
    assert errors
    first = errors[0].splitlines()[0]
    assert re.search(rf"(^|/)glsl/common/view\.glsl:{line}: error: `q' undeclared", first), errors[0]
    assert "hbao.frag:" not in errors[0]


@pytest.mark.parametrize("technique", list(BREAKS), ids=["default", "hbao"])
def test_missing_include_on_reload_keeps_the_program(live, glsl_copy, room, technique):
    scene, cam, s = room
    s = _technique(s, technique)
    name = BREAKS[technique][0]
    good = live.render(scene, cam, s)
    line = _edit(glsl_copy / name, '#include "common/view.glsl"', '#include "common/vieww.glsl"')
    errors = live.lib.reload()
    assert len(errors) == 1
    assert re.search(rf'glsl/{re.escape(name)}:{line}: #include "common/vieww\.glsl" not found', errors[0]), errors
    np.testing.assert_array_equal(live.render(scene, cam, s).color, good.color)


def test_first_use_compile_error_is_a_user_error_with_file_line(live, glsl_copy, room):
    scene, cam, s = room
    line = _edit(glsl_copy / "composite.frag", "uniform sampler2D u_color;", "uniform sampler2D u_color")
    with pytest.raises(ShaderSourceError, match=r"glsl/composite\.frag:\d+: error: syntax error") as e:
        live.render(scene, cam, s)
    reported = int(re.search(r"composite\.frag:(\d+):", str(e.value)).group(1))
    assert line <= reported <= line + 1  # Mesa names the token after the missing ';'


def test_uniform_set_on_spec_checks_declared_names(live):
    spec = ProgramSpec.make(vertex="common/fullscreen.vert", fragment="composite.frag", UPSAMPLE=0, MSAA_SAMPLES=1)
    with pytest.raises(KeyError, match="u_nope"):
        live.lib.set_uniforms(spec, {"u_nope": 1.0})
