"""`make mutants`: apply each mutant of tests/mutant_catalogue.py to a copy of the working tree,
run the tests that should notice it there, and print what happened.

    python tests/mutants.py glsl [--width 128] [--only ID,...]   # GLSL + settings-to-uniforms
    python tests/mutants.py python [--only ID,...]               # the Python users see
    python tests/mutants.py check                                 # every snippet still matches?

GLSL and uniform mutants run the regression suite (tests/test_regression.py) and report, over
its cases, the largest and the mean AO change (in 8-bit levels) from the references, and:
killed (the suite failed), survived (it passed though the output changed) or equivalent (no
case's output changed). `--width 128` runs it on llvmpipe at 128 bits, where the suite is in
tolerance mode; there a mutant stops at its first failing case (measured: llvmpipe renders every
case at 128 bits as at 256, so its AO change is the 256-bit run's; `--all-cases` compares them
all). Python mutants run their own test files first, then, if those pass, all of make test's
files; killed names the first failing test.

The working tree is never touched: the copy (files git tracks or would, with the package's
folders linked as the editable install maps them) is in a temporary folder, imported through
PYTHONPATH. The copy's baseline must pass before any mutant runs (for Python mutants: make
test's files, and each mutant's own files alone). Results go to out/mutants/<set>[-128].json;
`--splice` writes the tables into reference_images/README.md and tests/README.md."""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))

from mutant_catalogue import ALL, Mutant  # noqa: E402

LEVEL = 1.0 / 255.0


class SnippetError(SystemExit):
    pass


def check(mutants: list[Mutant], root: Path = REPO) -> list[str]:
    """Problems of snippets that no longer match (each must occur exactly once)."""
    bad = []
    seen = set()
    for m in mutants:
        if m.id in seen:
            bad.append(f"{m.id}: duplicate id")
        seen.add(m.id)
        path = root / m.file
        if not path.exists():
            bad.append(f"{m.id}: no file {m.file}")
            continue
        n = path.read_text().count(m.old)
        if n != 1:
            bad.append(f"{m.id}: its snippet occurs {n} times in {m.file} (re-point it): {m.old[:60]!r}")
    return bad


def snapshot(dst: Path) -> Path:
    """A copy of the working tree: what git tracks or would (untracked, not ignored), as a git
    repository of its own (tests ask git what it ignores), the package folders linked as the
    editable install maps them."""
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=REPO, capture_output=True,
                           check=True).stdout.decode().split("\0")
    for rel in filter(None, files):
        src = REPO / rel
        if src.is_file():
            (dst / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst / rel)
    for name in ("cli", "glsl", "scenes"):
        (dst / "ssao" / name).symlink_to(f"../{name}")
    git = ["git", "-c", "user.name=mutants", "-c", "user.email=mutants@localhost"]
    subprocess.run(git + ["init", "-q"], cwd=dst, check=True)
    subprocess.run(git + ["add", "-A"], cwd=dst, check=True)
    subprocess.run(git + ["commit", "-q", "-m", "snapshot"], cwd=dst, check=True)
    return dst


def _env(copy: Path, width: int | None) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTEST_", "SSAO_TEST_", "SSAO_REGRESSION"))}
    env.pop("LP_NATIVE_VECTOR_WIDTH", None)
    env["PYTHONPATH"] = str(copy) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    if width:
        env["LP_NATIVE_VECTOR_WIDTH"] = str(width)
    return env


def _pytest(copy: Path, args: list[str], env: dict, timeout: float):
    cmd = ["nice", "-n", "10", sys.executable, "-m", "pytest", "-q", "-rf", "-p", "no:randomly", "-p",
           "no:cacheprovider", "-o", f"ssao_report={copy / '_mutant_report' / 'index.html'}", *args]
    t0 = time.monotonic()
    try:
        r = subprocess.run(cmd, cwd=copy, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return None, "", time.monotonic() - t0
    return r.returncode, r.stdout + r.stderr, time.monotonic() - t0


def _first_failure(output: str) -> str:
    for line in output.splitlines():
        if line.startswith("FAILED ") or line.startswith("ERROR "):
            return line.split(" ", 1)[1].split(" - ")[0]
    return ""


def run_regression(copy: Path, env: dict, first_failure: bool = False):
    """The regression suite's pixel comparisons in the copy: (pytest exit code, per-case metrics).
    `first_failure`: stop at the first failing case (its verdict alone is wanted)."""
    metrics = copy / "_metrics.jsonl"
    metrics.unlink(missing_ok=True)
    e = dict(env, SSAO_REGRESSION_METRICS=str(metrics))
    args = ["tests/test_regression.py", "-k", "test_matches_reference"] + (["-x"] if first_failure else [])
    rc, out, secs = _pytest(copy, args, e, 1800)
    rows = [json.loads(ln) for ln in metrics.read_text().splitlines()] if metrics.exists() else []
    return rc, rows, out, secs


def judge_regression(rc, rows, out) -> dict:
    maxes = [r["max_error"] for r in rows]
    res = {"cases": len(rows), "max_levels": round(max(maxes, default=0.0) / LEVEL, 2),
           "mean_levels": round(sum(r["mean_error"] for r in rows) / max(len(rows), 1) / LEVEL, 5),
           "changed_cases": sum(1 for m in maxes if m > 0), "failed_cases": sum(1 for r in rows if r["verdict"] == "FAIL"),
           "modes": sorted({r["mode"] for r in rows})}
    if rc is None:
        res["verdict"] = "killed (timed out)"
    elif rc != 0 and not rows:
        res["verdict"] = "killed (no case rendered: does not compile)"
        res["why"] = _first_failure(out)
    elif rc != 0:
        res["verdict"] = "killed"
    elif res["changed_cases"] == 0:
        res["verdict"] = "equivalent"
    else:
        res["verdict"] = "survived"
    return res


def apply(copy: Path, m: Mutant) -> str:
    path = copy / m.file
    text = path.read_text()
    if text.count(m.old) != 1:
        raise SnippetError(f"{m.id}: its snippet no longer occurs once in {m.file}: re-point it")
    path.write_text(text.replace(m.old, m.new))
    return text


def run_set(which: str, only: set | None, width: int | None, out_json: Path, first_failure: bool = False) -> list[dict]:
    mutants = ALL["glsl"] + ALL["uniforms"] if which == "glsl" else ALL[which]
    if only:
        mutants = [m for m in mutants if m.id in only]
    bad = check(mutants)
    if bad:
        raise SnippetError("mutants that no longer match:\n  " + "\n  ".join(bad))
    results = []
    with tempfile.TemporaryDirectory(prefix="ssao-mutants-") as tmp:
        copy = snapshot(Path(tmp) / "tree")
        env = _env(copy, width)
        label = f"{which}{f' at {width} bits' if width else ''}"
        if which == "glsl":
            rc, rows, out, secs = run_regression(copy, env)
            base = judge_regression(rc, rows, out)
            if rc != 0 or base["changed_cases"]:
                raise SystemExit(f"the unmutated copy fails the regression suite ({label}): {out[-1500:]}")
            print(f"baseline ({label}): {base['cases']} cases, {base['modes']} mode, all equal ({secs:.0f} s)",
                  flush=True)
        else:
            rc, out, secs = _pytest(copy, ["-x"], env, 3600)
            if rc != 0:
                raise SystemExit(f"the unmutated copy fails make test's files: {out[-1500:]}")
            print(f"baseline: make test's files pass in the copy ({secs:.0f} s)", flush=True)
            # each mutant's own files run alone first: they must pass alone unmutated too, or a
            # failure of their own (an order dependence) would count as a kill
            for tests in sorted({m.tests for m in mutants if m.tests}):
                rc, out, secs = _pytest(copy, ["-x", *tests], env, 1800)
                if rc != 0:
                    raise SystemExit(f"the unmutated copy fails {' '.join(tests)} run alone: "
                                     f"{_first_failure(out) or out[-1500:]}")
            print("baseline: each mutant's own test files pass alone in the copy", flush=True)
        for i, m in enumerate(mutants, 1):
            original = apply(copy, m)
            try:
                if which == "glsl":
                    rc, rows, out, secs = run_regression(copy, env, first_failure)
                    res = judge_regression(rc, rows, out)
                else:
                    res = run_python(copy, env, m)
                    secs = res.pop("seconds")
            finally:
                (copy / m.file).write_text(original)
            res.update(id=m.id, file=m.file, what=m.what)
            results.append(res)
            shown = (f"max {res['max_levels']:g}/255, mean {res['mean_levels']:.3g}/255, "
                     f"{res['changed_cases']} cases changed" if which == "glsl" else res.get("by", ""))
            print(f"[{i}/{len(mutants)}] {m.id}: {res['verdict']} ({shown}; {secs:.0f} s)", flush=True)
            _save(out_json, which, width, results, keep_others=bool(only))
    return results


def _save(out_json: Path, which: str, width, results: list[dict], keep_others: bool) -> None:
    """Write the results; a run of some mutants (--only) replaces theirs in the file and keeps
    the others', in the catalogue's order."""
    merged = results
    if keep_others and out_json.exists():
        old = {r["id"]: r for r in json.loads(out_json.read_text())["results"]}
        old.update({r["id"]: r for r in results})
        order = [m.id for ms in ALL.values() for m in ms]
        merged = sorted(old.values(), key=lambda r: order.index(r["id"]) if r["id"] in order else len(order))
    out_json.parent.mkdir(parents=True, exist_ok=True)
    out_json.write_text(json.dumps({"set": which, "width": width, "results": merged}, indent=1) + "\n")


def run_python(copy: Path, env: dict, m: Mutant) -> dict:
    t0 = time.monotonic()
    if m.tests:
        rc, out, _ = _pytest(copy, ["-x", *m.tests], env, 1800)
        if rc != 0:
            return {"verdict": "killed", "by": _first_failure(out) or f"exit {rc}", "stage": "its files",
                    "seconds": time.monotonic() - t0}
    rc, out, _ = _pytest(copy, ["-x"], env, 3600)
    if rc != 0:
        return {"verdict": "killed", "by": _first_failure(out) or f"exit {rc}", "stage": "make test",
                "seconds": time.monotonic() - t0}
    return {"verdict": "survived", "by": "make test's files pass", "stage": "make test",
            "seconds": time.monotonic() - t0}


# --- tables ---------------------------------------------------------------------------------------

def goal_line(results: list[dict]) -> str:
    over = [r for r in results if r["max_levels"] > 1]
    missed = [r["id"] for r in over if not r["verdict"].startswith("killed")]
    eq = sum(1 for r in results if r["verdict"] == "equivalent")
    killed = sum(1 for r in results if r["verdict"].startswith("killed"))
    return (f"{len(results)} mutants: {killed} killed, {len(results) - killed - eq} survived, {eq} equivalent; "
            f"{len(over)} change some output by more than 1/255, of which "
            + ("all are killed" if not missed else f"{len(missed)} survive: {', '.join(missed)}"))


def glsl_table(r256: list[dict], r128: list[dict] | None) -> str:
    by128 = {r["id"]: r for r in (r128 or [])}
    head = ("| mutant | file | what | max ΔAO (levels) | mean ΔAO (levels) | cases changed | 256 bits (exact) |"
            + (" 128 bits (tolerance) |" if r128 else ""))
    lines = [head, "|" + " --- |" * (head.count("|") - 1)]
    for r in r256:
        row = (f"| {r['id']} | {r['file']} | {r['what']} | {r['max_levels']:g} | {r['mean_levels']:.3g} | "
               f"{r['changed_cases']}/{r['cases']} | {r['verdict']} |")
        if r128:
            row += f" {by128.get(r['id'], {}).get('verdict', 'not run')} |"
        lines.append(row)
    return "\n".join(lines)


def python_table(results: list[dict]) -> str:
    lines = ["| mutant | file | what | verdict | by |", "| --- | --- | --- | --- | --- |"]
    for r in results:
        lines.append(f"| {r['id']} | {r['file']} | {r['what']} | {r['verdict']} | `{r.get('by', '')}` |")
    killed = sum(1 for r in results if r["verdict"] == "killed")
    lines.append("")
    lines.append(f"{killed} of {len(results)} killed ({100.0 * killed / max(len(results), 1):.0f} %).")
    return "\n".join(lines)


TABLES_TAG = "mutation-tables"  # <!-- mutation-tables:begin --> ... :end in the two READMEs


def tables_markdown(folder: Path) -> str:
    def load(name):
        p = folder / f"{name}.json"
        return json.loads(p.read_text())["results"] if p.exists() else None

    g256, g128, py = load("glsl"), load("glsl-128"), load("python")
    parts = []
    if g256:
        parts += ["### GLSL and settings-to-uniforms mutants, judged by the regression suite", "",
                  f"At 256 bits (exact mode): {goal_line(g256)}.", ""]
        if g128:
            parts += [f"At 128 bits (tolerance mode): {goal_line(g128)}.", ""]
        parts += [glsl_table(g256, g128), ""]
    if py:
        parts += ["### Python mutants of what users see, judged by make test's files", "", python_table(py)]
    return "\n".join(parts).rstrip()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("set", choices=("glsl", "python", "check", "tables"))
    p.add_argument("--width", type=int, choices=(128, 256), help="LP_NATIVE_VECTOR_WIDTH for the glsl set")
    p.add_argument("--only", help="only these mutant ids (comma-separated)")
    p.add_argument("--all-cases", action="store_true",
                   help="at 128 bits, compare every case of a mutant (default: stop at its first failing case; "
                        "its AO change is measured at 256 bits, where the renders are the same)")
    p.add_argument("--out", type=Path, default=REPO / "out" / "mutants", help="results folder (default out/mutants)")
    p.add_argument("--splice", action="store_true",
                   help="write the tables into reference_images/README.md and tests/README.md")
    args = p.parse_args(argv)
    if args.set == "check":
        bad = check([m for ms in ALL.values() for m in ms])
        print("\n".join(bad) if bad else f"all {sum(map(len, ALL.values()))} mutants match their files")
        return 1 if bad else 0
    if args.set != "tables":
        only = set(args.only.split(",")) if args.only else None
        name = args.set + ("-128" if args.width == 128 else "")
        width = args.width if args.width == 128 else None
        results = run_set(args.set, only, width, args.out / f"{name}.json",
                          first_failure=width == 128 and not args.all_cases)
        if args.set == "glsl":
            print(goal_line(results))
        else:
            print(python_table(results).splitlines()[-1])
    block = tables_markdown(args.out)
    if args.splice and block:
        from ssao.evaluation.evaluate import splice

        for path in (REPO / "reference_images" / "README.md", REPO / "tests" / "README.md"):
            splice(path, block, TABLES_TAG)
    if args.set == "tables":
        print(block)
    return 0


if __name__ == "__main__":
    sys.exit(main())
