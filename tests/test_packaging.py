"""The wheel ships the shaders, scenes, presets, the view catalogue and the tune table, and the
console script."""
from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_wheel_contains_shaders_scenes_presets(tmp_path):
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
                        "-w", str(tmp_path), str(ROOT)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    wheel = next(tmp_path.glob("ssao-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    for shader in sorted(p.relative_to(ROOT / "glsl") for p in (ROOT / "glsl").rglob("*") if p.suffix in (".frag", ".vert", ".glsl", ".comp")):
        assert f"ssao/glsl/{shader.as_posix()}" in names, shader
    for scene in ("nave", "room", "spheres", "thin"):
        assert f"ssao/scenes/{scene}.glb" in names
    assert "ssao/render/presets/8x8.toml" in names and "ssao/cli/main.py" in names
    assert "ssao/evaluation/views.toml" in names and "ssao/evaluation/tune_space.toml" in names  # views and the tune table
    entry = next(n for n in names if n.endswith("entry_points.txt"))
    assert "ssao = ssao.cli.main:main" in zipfile.ZipFile(wheel).read(entry).decode()
