"""Measure how far honest renderers differ from the reference images: `make spreads`.

Every case of tests/test_regression.py is rendered by a worker process per variant, a renderer
or a way of running one that should give the same picture (llvmpipe at 128 and 256 bits, with
fewer CPU features, one thread, without LLVM's optimizations, other sampling paths; OSMesa;
another Mesa release, and zink on lavapipe, from Debian's backports where they can be
fetched). Each render is compared with the stored reference, level by level, and the result
per case and variant goes to reference_images/spread.json (what tolerance mode allows, see
ssao.images.regression), its summary to reference_images/README.md, and the envelope over all cases
to ssao/images/spread_envelope.json (the pytest plugin's default for other projects).

The pictures of tests/test_sample_models.py (colour with AO, `ssao render` as a user runs it) are
measured the same way against tests/fixtures/shading/references/, into the spread.json there.

    python tests/spreads.py [--variants NAME,...] [--suites regression,shading] [--no-other-mesa]

The references must be this machine's renders: the reference variant is checked to match them
exactly first (else: `make references`)."""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import astuple, dataclass
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))

# The Mesa release fetched for the other-Mesa variants: Debian bookworm-backports' (built on
# the same LLVM 15, so the difference measured is Mesa's own).
OTHER_MESA = "25.0.7-2~bpo12+1"
OTHER_MESA_NAME = "mesa-25.0.7"
OTHER_MESA_PACKAGES = ("mesa-libgallium", "libegl-mesa0", "libgbm1", "mesa-vulkan-drivers")
OTHER_MESA_DEPS = ("libdrm2=2.4.123-1~bpo12+1", "libdrm-amdgpu1=2.4.123-1~bpo12+1",
                   "libdrm-intel1=2.4.123-1~bpo12+1", "libvulkan1")
BACKPORTS = "".join(f"deb [signed-by=/usr/share/keyrings/debian-archive-keyring.gpg] http://deb.debian.org/debian {s} main\n"
                    for s in ("bookworm", "bookworm-backports"))


def variants(other_mesa: Path | None) -> dict:
    """name -> (how it is run, extra environment). The first is this machine's default."""
    v = {
        "llvmpipe-256": ("llvmpipe as it runs here (EGL, the reference)", {}),
        "llvmpipe-128": ("LP_NATIVE_VECTOR_WIDTH=128", {"LP_NATIVE_VECTOR_WIDTH": "128"}),
        "llvmpipe-sse4.1": ("GALLIUM_OVERRIDE_CPU_CAPS=sse4.1 (a CPU without AVX, AVX2, FMA, F16C)",
                            {"GALLIUM_OVERRIDE_CPU_CAPS": "sse4.1"}),
        "llvmpipe-ssse3": ("GALLIUM_OVERRIDE_CPU_CAPS=ssse3 (a CPU without SSE4.1 either)",
                           {"GALLIUM_OVERRIDE_CPU_CAPS": "ssse3"}),
        "llvmpipe-1-thread": ("LP_NUM_THREADS=1", {"LP_NUM_THREADS": "1"}),
        "llvmpipe-nopt": ("GALLIVM_PERF=nopt (no LLVM optimization passes)", {"GALLIVM_PERF": "nopt"}),
        "llvmpipe-sampling": ("GALLIVM_PERF=no_aos_sampling,no_quad_lod,brilinear,rho_approx",
                              {"GALLIVM_PERF": "no_aos_sampling,no_quad_lod,brilinear,rho_approx"}),
        "llvmpipe-lp-perf": ("LP_PERF=no_rast_linear,no_mip_linear", {"LP_PERF": "no_rast_linear,no_mip_linear"}),
        "osmesa": ("OSMesa (SSAO_GL_BACKEND=osmesa)", {"SSAO_GL_BACKEND": "osmesa"}),
        "osmesa-128": ("OSMesa at LP_NATIVE_VECTOR_WIDTH=128",
                       {"SSAO_GL_BACKEND": "osmesa", "LP_NATIVE_VECTOR_WIDTH": "128"}),
    }
    if other_mesa is not None:
        lib = other_mesa / "usr/lib/x86_64-linux-gnu"
        base = {"__EGL_VENDOR_LIBRARY_FILENAMES": str(other_mesa / "egl.json"), "LD_LIBRARY_PATH": str(lib),
                "SSAO_GL_BACKEND": "egl"}
        v[OTHER_MESA_NAME] = (f"Mesa {OTHER_MESA} llvmpipe (Debian backports)", base)
        v[f"{OTHER_MESA_NAME}-128"] = (f"Mesa {OTHER_MESA} llvmpipe, LP_NATIVE_VECTOR_WIDTH=128",
                                      {**base, "LP_NATIVE_VECTOR_WIDTH": "128"})
        v[f"zink-lavapipe-{OTHER_MESA_NAME[5:]}"] = (
            f"Mesa {OTHER_MESA} zink (OpenGL on Vulkan) over lavapipe",
            {**base, "VK_ICD_FILENAMES": str(other_mesa / "lvp.json"), "LIBGL_ALWAYS_SOFTWARE": "1",
             "GALLIUM_DRIVER": "zink", "ZINK_DEBUG": "cpu"})
    return v


# --- the other Mesa ------------------------------------------------------------------------------

def fetch_other_mesa(cache: Path) -> Path | None:
    """Debian backports' Mesa unpacked under `cache` (apt-get download into private apt folders:
    the system's own sources and packages are untouched). None, with a note, where it fails."""
    root = cache / f"mesa-{OTHER_MESA}"
    if (root / "egl.json").exists():
        return root
    if not shutil.which("apt-get") or not shutil.which("dpkg"):
        print("note: no apt-get/dpkg here: the other-Mesa variants are not measured", file=sys.stderr)
        return None
    work = Path(tempfile.mkdtemp(prefix="ssao-mesa-"))
    try:
        (work / "lists/partial").mkdir(parents=True)
        (work / "cache/archives/partial").mkdir(parents=True)
        (work / "sources.list").write_text(BACKPORTS)
        opts = [f"-oDir::Etc::sourcelist={work / 'sources.list'}", "-oDir::Etc::sourceparts=/nonexistent",
                f"-oDir::State::Lists={work / 'lists'}", f"-oDir::Cache={work / 'cache'}", "-oDebug::NoLocking=1",
                "-oAPT::Sandbox::User=root"]
        subprocess.run(["apt-get", *opts, "update", "-q"], check=True, capture_output=True)
        debs = work / "debs"
        debs.mkdir()
        pkgs = [f"{p}={OTHER_MESA}" for p in OTHER_MESA_PACKAGES] + list(OTHER_MESA_DEPS)
        subprocess.run(["apt-get", *opts, "download", *pkgs], check=True, capture_output=True, cwd=debs)
        tmp = cache / f".mesa-{OTHER_MESA}.tmp"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        for deb in sorted(debs.glob("*.deb")):
            subprocess.run(["dpkg", "-x", str(deb), str(tmp)], check=True)
        lib = tmp / "usr/lib/x86_64-linux-gnu"
        (tmp / "egl.json").write_text(json.dumps(
            {"file_format_version": "1.0.0", "ICD": {"library_path": str(root / "usr/lib/x86_64-linux-gnu/libEGL_mesa.so.0")}}))
        (tmp / "lvp.json").write_text(json.dumps(
            {"file_format_version": "1.0.0", "ICD": {"library_path": str(root / "usr/lib/x86_64-linux-gnu/libvulkan_lvp.so"),
                                                     "api_version": "1.4.305"}}))
        assert (lib / "libEGL_mesa.so.0").exists()
        shutil.rmtree(root, ignore_errors=True)
        tmp.rename(root)
        return root
    except (subprocess.CalledProcessError, OSError, AssertionError) as exc:
        err = getattr(exc, "stderr", b"") or b""
        print(f"note: could not fetch Mesa {OTHER_MESA} from bookworm-backports ({exc}; "
              f"{err.decode(errors='replace').strip()[-200:]}): the other-Mesa variants are not measured",
              file=sys.stderr)
        return None
    finally:
        shutil.rmtree(work, ignore_errors=True)


# --- rendering -----------------------------------------------------------------------------------

SHADING = HERE / "fixtures" / "shading"
SHADING_SPREAD_FILE = SHADING / "references" / "spread.json"
SHADING_PREFIX = "shading--"  # a shading picture's key in a worker's npz


def shading_renders() -> list[str]:
    return list(json.loads((SHADING / "models.json").read_text())["renders"])


def shading_reference(name: str) -> np.ndarray:
    """A shading reference picture as 8-bit levels, HxWxC."""
    from ssao.images import io as images

    return np.rint(images.read_image(SHADING / "references" / f"{name}.png") * 255.0).astype(np.int16)


def render_shading(folder: Path) -> dict:
    """Every picture of tests/test_sample_models.py, made as the test makes it (`ssao render`,
    in this process), as uint8 levels HxWxC."""
    sys.path.insert(0, str(SHADING))
    from make_models import render_argv

    from ssao.cli.main import main as ssao_main
    from ssao.images import io as images

    levels = {}
    for name in shading_renders():
        png = folder / f"shading-{name}.png"
        rc = ssao_main(render_argv(name, str(png)))
        if rc != 0:
            raise RuntimeError(f"ssao render for the shading picture {name} exited {rc}")
        levels[SHADING_PREFIX + name] = np.rint(images.read_image(png) * 255.0).astype(np.uint8)
    return levels


def worker(out: Path, suites: list[str]) -> None:
    """Render every case of `suites` here (this process's environment picks the renderer) to
    `out`: an npz of uint8 levels per case, and the renderer's identity."""
    from test_regression import CASES, missing_feature, render_case

    from ssao.images import regression
    from ssao.render.pipeline import Renderer

    r = Renderer(glsl_dir=os.environ.get("SSAO_TEST_GLSL_DIR") or None)
    try:
        ident = regression.renderer_identity(r.ctx)
        levels, skipped = {}, {}
        for case in CASES if "regression" in suites else ():
            why = missing_feature(r, case)
            if why:
                skipped[case.id] = why
                continue
            levels[case.id] = np.rint(render_case(r, case)[:, :, 0] * 255.0).astype(np.uint8)
    finally:
        r.release()
    if "shading" in suites:
        levels.update(render_shading(out.parent))
    np.savez_compressed(out, **levels)
    out.with_suffix(".json").write_text(json.dumps({"renderer": ident, "skipped": skipped}))


def run_variant(name: str, env: dict, folder: Path, suites: list[str]) -> tuple[dict, dict] | None:
    out = folder / f"{name}.npz"
    e = {k: v for k, v in os.environ.items() if k not in ("LP_NATIVE_VECTOR_WIDTH", "GALLIUM_OVERRIDE_CPU_CAPS")}
    e.update(env)
    t0 = time.perf_counter()
    r = subprocess.run(["nice", "-n", "10", sys.executable, str(Path(__file__).resolve()), "--worker", str(out),
                        "--suites", ",".join(suites)],
                       env=e, capture_output=True, text=True, cwd=REPO)
    if r.returncode != 0:
        print(f"{name}: failed ({r.stderr.strip().splitlines()[-1] if r.stderr.strip() else r.returncode})",
              file=sys.stderr)
        return None
    meta = json.loads(out.with_suffix(".json").read_text())
    with np.load(out) as z:
        levels = {k: z[k] for k in z.files}
    print(f"{name}: {regression_describe(meta['renderer'])}, {len(levels)} cases in {time.perf_counter() - t0:.0f} s",
          flush=True)
    return meta, levels


def regression_describe(ident):
    from ssao.images import regression

    return regression.describe_renderer(ident)


# --- tables --------------------------------------------------------------------------------------

TABLE_TAG = "spread-table"  # <!-- spread-table:begin --> ... :end in reference_images/README.md


def summary_markdown(table, order) -> str:
    from ssao.images.regression import CaseSpread, tolerance_from_spread

    lines = [f"Measured {table.about['date']} by `{table.about['command']}` on {table.about['machine']}; "
             f"{len(table.cases)} cases, each compared level by level with its reference.", "",
             "| variant | how it was run | renderer | cases | identical | largest (levels) | cases with pixels >1 level off | worst share >1 level |",
             "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: |"]
    for name in order:
        v = table.variants[name]
        per = [(cid, s[name]) for cid, s in table.cases.items() if name in s]
        same = sum(1 for _, s in per if s.max_levels == 0)
        worst = max((s.max_levels for _, s in per), default=0)
        over = sum(1 for _, s in per if s.over_one_percent > 0)
        share = max((s.over_one_percent for _, s in per), default=0.0)
        r = v["renderer"]
        lines.append(f"| {name} | {v['how']} | {r.get('GL_RENDERER')}, {r.get('GL_VERSION')} | {len(per)} | {same} | "
                     f"{worst} | {over} | {share:.3g} % |")
    env = CaseSpread.envelope(s for per in table.cases.values() for s in per.values())
    t = tolerance_from_spread(env)
    lines += ["", f"Envelope over every case and variant: largest {env.max_levels} levels, at most "
                  f"{env.over_one_percent:.3g} % of a case's pixels more than one level off. Tolerance mode's "
                  f"tolerance for an unmeasured case: {t.describe()}."]
    return "\n".join(lines)


@dataclass(frozen=True)
class Suite:
    """One set of references measured: its cases' references, where its spread and table go."""

    refs: dict          # case id -> the reference as int16 levels, HxWxC
    spread_file: Path
    readme: Path        # the summary table's markdown (between the spread-table markers)
    prefix: str         # a case's key in a worker's npz is prefix + case id
    same_levels: int    # on the references' own renderer, no case may be further off (else stale)
    envelope: bool      # whether its envelope is the pytest plugin's default (ssao/images/spread_envelope.json)


def load_suites(names: list[str]) -> dict:
    """suite name -> Suite, for the names asked for."""
    from test_regression import CASES, SPREAD_FILE, read_reference

    out = {}
    if "regression" in names:
        refs = {c.id: np.rint(read_reference(c.reference_path)[:, :, :1] * 255.0).astype(np.int16) for c in CASES
                if c.reference_path.exists()}
        out["regression"] = Suite(refs, SPREAD_FILE, SPREAD_FILE.parent / "README.md", "", 1, True)
    if "shading" in names:
        # the shading test allows a level on a few edge pixels even on its own renderer
        refs = {n: shading_reference(n) for n in shading_renders()}
        out["shading"] = Suite(refs, SHADING_SPREAD_FILE, SHADING / "README.md", SHADING_PREFIX, 2, False)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--worker", type=Path, help=argparse.SUPPRESS)
    p.add_argument("--variants", help="only these variants (comma-separated names)")
    p.add_argument("--suites", default="regression,shading",
                   help="which references to measure: regression (reference_images/), shading "
                        "(tests/fixtures/shading/references/), or both (the default)")
    p.add_argument("--no-other-mesa", action="store_true", help="do not fetch Debian backports' Mesa")
    p.add_argument("--cache", type=Path, default=Path(os.environ.get("SSAO_CACHE_DIR", Path.home() / ".cache/ssao")),
                   help="where the other Mesa is unpacked (default: ~/.cache/ssao)")
    p.add_argument("--keep", type=Path, help="keep the renders (npz per variant) in this folder")
    args = p.parse_args(argv)
    suite_names = [n.strip() for n in args.suites.split(",") if n.strip()]
    if not suite_names or any(n not in ("regression", "shading") for n in suite_names):
        p.error(f"--suites: regression, shading or both, not {args.suites!r}")
    if args.worker:
        worker(args.worker, suite_names)
        return 0

    from ssao.images import regression
    from ssao.images.io import write_text
    from ssao.images.regression import CaseSpread, SpreadTable

    other = None if args.no_other_mesa else fetch_other_mesa(args.cache)
    all_variants = variants(other)
    names = list(all_variants) if not args.variants else [n.strip() for n in args.variants.split(",")]
    unknown = [n for n in names if n not in all_variants]
    if unknown:
        p.error(f"unknown variant(s) {', '.join(unknown)} (known: {', '.join(all_variants)})")
    suites = load_suites(suite_names)
    folder = args.keep or Path(tempfile.mkdtemp(prefix="ssao-spreads-"))
    folder.mkdir(parents=True, exist_ok=True)
    tables, recorded = {}, {}
    for suite, su in suites.items():
        # A run of some variants only keeps the others' measurements.
        old = SpreadTable.load(su.spread_file) if args.variants else None
        t = SpreadTable(variants={}, cases={}, about={})
        if old is not None:
            t.variants = {n: v for n, v in old.variants.items() if n not in names}
            t.cases = {cid: {n: s for n, s in per.items() if n not in names} for cid, per in old.cases.items()}
        tables[suite] = t
        recorded[suite] = regression.read_json(su.spread_file.parent / regression.RENDERER_FILE)
    try:
        for name in names:
            how, env = all_variants[name]
            got = run_variant(name, env, folder, suite_names)
            if got is None:
                continue
            meta, levels = got
            for suite, su in suites.items():
                table = tables[suite]
                table.variants[name] = {"how": how, "renderer": meta["renderer"],
                                        "skipped": {k[len(su.prefix):]: v for k, v in meta["skipped"].items()
                                                    if k.startswith(su.prefix)}}
                for cid, ref in su.refs.items():
                    img = levels.get(su.prefix + cid)
                    if img is None:
                        continue
                    got_img = img.astype(np.float64).reshape(ref.shape[:2] + (-1,))
                    if got_img.shape != ref.shape:
                        print(f"error: {name}: {cid} is {got_img.shape}, its reference {ref.shape}", file=sys.stderr)
                        return 1
                    table.cases.setdefault(cid, {})[name] = CaseSpread.measure(got_img / 255.0, ref / 255.0)
                if name == "llvmpipe-256" and regression.same_renderer(recorded[suite], meta["renderer"]):
                    limit = su.same_levels
                    stale = [cid for cid, per in table.cases.items() if name in per and per[name].max_levels > limit]
                    if stale:
                        print(f"error: {name} is the {suite} references' renderer but {len(stale)} of them differ "
                              f"by more than {limit} level(s) ({', '.join(stale[:5])}...): make those references "
                              f"again first", file=sys.stderr)
                        return 1
    finally:
        if not args.keep:
            shutil.rmtree(folder, ignore_errors=True)
    if not any(t.variants for t in tables.values()):
        print("error: no variant rendered", file=sys.stderr)
        return 1
    import platform

    from ssao.evaluation.evaluate import splice

    for suite, su in suites.items():
        table = tables[suite]
        table.about = {"date": time.strftime("%Y-%m-%d"), "command": "make spreads (python tests/spreads.py)",
                       "machine": f"{platform.machine()} {regression.cpu_flags()}, {os.cpu_count()} cores",
                       "units": "per case and variant: [largest difference in 8-bit levels, % of pixels more than "
                                "one level off, % of pixels differing at all, mean difference in levels]",
                       "reference": recorded[suite]}
        write_text(su.spread_file, table.to_json())
        if su.envelope:
            env = CaseSpread.envelope(s for per in table.cases.values() for s in per.values())
            write_text(REPO / "ssao/images/spread_envelope.json", json.dumps(
                {"about": "the largest difference measured between honest renderers over ssao's reference cases "
                          "(reference_images/spread.json, make spreads)", "envelope": list(astuple(env)),
                 "variants": sorted(table.variants)}, indent=1) + "\n")
        # variants kept from an earlier run (another Mesa not fetched this time) stay in the table
        order = [n for n in all_variants if n in table.variants] + [n for n in table.variants if n not in all_variants]
        block = summary_markdown(table, order)
        splice(su.readme, block, TABLE_TAG)
        print(f"{suite}:\n{block}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
