"""Tests that need an optional system package skip where it is missing, naming the package,
and fail instead where SSAO_REQUIRE_OPTIONAL is set (CI); `make test` ends with a line that
names what was skipped."""
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TEST = "tests/test_core.py::test_egl_and_osmesa_agree"


def _pytest(test=TEST, **env):
    e = {k: v for k, v in os.environ.items() if k not in ("SSAO_REQUIRE_OPTIONAL", "SSAO_HIDE_OPTIONAL")}
    e.update(env)
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider", test],
                       cwd=ROOT, capture_output=True, text=True, env=e, timeout=120)
    return r.returncode, r.stdout.strip().splitlines()


def test_missing_optional_package_skips_with_its_name():
    rc, lines = _pytest(SSAO_HIDE_OPTIONAL="osmesa")
    assert rc == 0, lines
    assert any("SKIPPED" in ln and "install the system package libosmesa6" in ln for ln in lines), lines
    assert lines[-1] == "optional backends skipped: OSMesa (install libosmesa6)", lines


def test_missing_optional_package_fails_where_required():
    rc, lines = _pytest(SSAO_HIDE_OPTIONAL="osmesa", SSAO_REQUIRE_OPTIONAL="1")
    assert rc == 1, lines
    assert any("SSAO_REQUIRE_OPTIONAL is set: install libosmesa6" in ln for ln in lines), lines
    assert lines[-1] == "optional backends missing, tests failed: OSMesa (install libosmesa6)", lines


MODELS_TEST = "tests/test_evaluate.py::test_real_models_load"


def test_unfetched_real_models_skip_with_the_command_and_fail_where_required():
    rc, lines = _pytest(MODELS_TEST, SSAO_HIDE_OPTIONAL="models")
    assert rc == 0, lines
    assert sum("SKIPPED" in ln for ln in lines) == 3 and any("run `ssao models fetch`" in ln for ln in lines), lines
    rc, lines = _pytest(MODELS_TEST, SSAO_HIDE_OPTIONAL="models", SSAO_REQUIRE_OPTIONAL="1")
    assert rc == 1 and any("3 failed" in ln for ln in lines), lines
    assert any("SSAO_REQUIRE_OPTIONAL is set" in ln for ln in lines), lines
