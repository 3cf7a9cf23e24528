"""Docs are code: every `sh`/`bash`/`python` block of README.md and docs/*.md runs as written.

How a block runs and the markers that change it (`<!-- doc-test: skip REASON -->`, `display`,
`replace 'OLD' 'NEW'`) are in README.md's "Docs are tested" and tests/doc_blocks.py. In short:
each doc file gets a scratch copy of the repo with an empty out/, its blocks run there in order,
shell blocks under `bash -e -o pipefail` with the venv's bin first on PATH, python blocks each as
a script. A skipped block's ssao lines are still parsed by ssao's own parser, and every `--flag`
the docs name must exist, so a removed flag fails here even where its block is too long to run.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from doc_blocks import (all_parsers, check_ssao_args, collect, import_errors, makefile_ssao_commands,
                        shell_commands, ssao_argv)

ROOT = Path(__file__).resolve().parent.parent
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BLOCK_TIMEOUT_S = 120
# never copied into a doc's scratch folder: the package sources would shadow the installed ssao
_NOT_COPIED = {".git", ".venv", "out", "ssao", "cli", "build", "ssao.egg-info"}
# flags of other tools that the docs' prose names
OTHER_TOOLS_FLAGS = {"--nthreads", "--regenerate-references", "--host", "--port",
                     "--ssao-regenerate", "--randomly-seed"}  # pytest: ssao's plugin, pytest-randomly

_collected = [collect(doc) for doc in DOCS]
BLOCKS = [b for blocks, _ in _collected for b in blocks]
MARKER_ERRORS = [e for _, errors in _collected for e in errors]


def _build_parser():
    from ssao.cli.main import build_parser

    return build_parser()


def _params():
    for b in BLOCKS:
        if b.kind is None:
            continue
        marks = [pytest.mark.needs_system("xvfb")] if b.display and not b.skip else []
        yield pytest.param(b, id=b.id, marks=marks)


def _repo_files() -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                             capture_output=True, check=True).stdout
        names = [Path(n) for n in out.decode().split("\0") if n]
    except (OSError, subprocess.CalledProcessError):  # not a git checkout (an sdist)
        names = [p.relative_to(ROOT) for p in ROOT.rglob("*") if p.is_file()]
    return [n for n in names if n.parts[0] not in _NOT_COPIED and (ROOT / n).is_file()]


@pytest.fixture(scope="session")
def scratch(tmp_path_factory):
    """doc name -> its scratch folder (a copy of the repo with an empty out/), made on first use."""
    made: dict[str, Path] = {}
    files = _repo_files()

    def get(doc: Path) -> Path:
        if doc.name not in made:
            root = tmp_path_factory.mktemp(f"doc-{doc.stem}")
            for rel in files:
                (root / rel).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(ROOT / rel, root / rel)
            (root / "out").mkdir()
            made[doc.name] = root
        return made[doc.name]

    return get


def _parse_errors(text: str) -> list[str]:
    errors = []
    for cmd in shell_commands(text):
        argv = ssao_argv(cmd)
        if argv is None:
            continue
        why = check_ssao_args(argv, _build_parser)
        if why:
            errors.append(f"`{' '.join(cmd)}`: {why}")
    return errors


def run_block(block, cwd: Path, script_dir: Path) -> subprocess.CompletedProcess:
    """Run a block's text (its replacements made) in `cwd`; the script lives outside `cwd`, so a
    python block imports the installed ssao, not a copy."""
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env["PYTHONUNBUFFERED"] = "1"
    script = script_dir / f"{block.doc.stem}_{block.line}.{'py' if block.kind == 'python' else 'sh'}"
    script.write_text(block.runnable_text())
    argv = [sys.executable, str(script)] if block.kind == "python" else ["bash", "-e", "-o", "pipefail", str(script)]
    if block.display:
        argv = ["xvfb-run", "-a", "-s", "-screen 0 1280x1024x24 -nolisten tcp", *argv]
    proc = subprocess.Popen(argv, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=BLOCK_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
        pytest.fail(f"{block.id}: still running after {BLOCK_TIMEOUT_S} s: write a smaller size into the block, or "
                    f"mark it `<!-- doc-test: skip long: ... -->`\n{out[-3000:]}", pytrace=False)
    return subprocess.CompletedProcess(argv, proc.returncode, out, "")


@pytest.mark.parametrize("block", list(_params()))
def test_doc_block(block, scratch, tmp_path):
    """The block runs as written (exit 0); a skipped one's ssao lines parse and its python compiles."""
    if block.kind == "sh":
        errors = _parse_errors(block.text)
        assert not errors, f"{block.id}: " + "\n".join(errors)
    if block.skip:
        if block.kind == "python":
            compile(block.text, block.id, "exec")
            errors = import_errors(block.text)
            assert not errors, f"{block.id}: " + "\n".join(errors)
        pytest.skip(f"{block.id}: {block.skip}")
    proc = run_block(block, scratch(block.doc), tmp_path)
    assert proc.returncode == 0, f"{block.id} exited {proc.returncode}:\n{block.runnable_text()}\n--- output:\n" \
                                 f"{proc.stdout[-4000:]}"


def test_doc_markers_are_valid():
    """A mistyped marker fails instead of silently changing how a block runs."""
    assert not MARKER_ERRORS, "\n".join(MARKER_ERRORS)


def test_docs_have_runnable_blocks():
    """The collector finds the docs' blocks (a broken fence pattern would find none and pass)."""
    runnable = [b for b in BLOCKS if b.kind and not b.skip]
    assert len({b.doc for b in runnable}) >= 3, [b.id for b in runnable]


def _prose_and_unrun_text(doc: Path) -> str:
    """A doc without its run blocks (those are checked by running them)."""
    lines = doc.read_text(encoding="utf-8").splitlines()
    for b in BLOCKS:
        if b.doc == doc and b.kind:
            for k in range(b.line - 1, min(len(lines), b.line + b.text.count("\n") + 1)):
                lines[k] = ""
    return "\n".join(lines)


def test_every_flag_the_docs_name_exists():
    """Every `--flag` in the docs' inline code, tables and unrun blocks is an option of some ssao
    command (or a listed flag of another tool): deleting or renaming a flag that prose names fails."""
    import re

    known = set(OTHER_TOOLS_FLAGS)
    for _, parser in all_parsers(_build_parser()):
        known |= {o for o in parser._option_string_actions if o.startswith("--")}
    missing = []
    for doc in DOCS:
        text = _prose_and_unrun_text(doc)
        for code in re.findall(r"`([^`\n]+)`", text) + re.findall(r"^ {4,}(\S.*)$", text, flags=re.M):
            for flag in re.findall(r"(?<![\w-])(--[a-z][a-z0-9-]*)", code):
                if flag not in known:
                    missing.append(f"{doc.name}: {flag} (in `{code.strip()}`)")
    assert not missing, "flags the docs name that no ssao command has:\n" + "\n".join(missing)


def test_doc_ssao_lines_in_unrun_blocks_parse():
    """`$ ssao ...` lines of transcripts (text/console blocks) are commands a reader copies: they parse."""
    errors = []
    for b in BLOCKS:
        if b.kind:
            continue
        for line in b.text.splitlines():
            if line.startswith("$ ssao ") or line.startswith("$ python -m ssao "):
                errors += [f"{b.id}: {e}" for e in _parse_errors(line[2:])]
    assert not errors, "\n".join(errors)


# Docs that record measurements (their blocks take minutes to hours) and the Makefile: not
# run, but their ssao commands must parse and their scripts' ssao imports resolve.
RECORDS = [ROOT / "QUALITY.md", ROOT / "BENCHMARKS.md", ROOT / "reference_images" / "README.md",
           ROOT / "scenes" / "README.md"]


@pytest.mark.parametrize("doc", [p for p in RECORDS if p.exists()], ids=lambda p: p.name if p.parent == ROOT
                         else f"{p.parent.name}/{p.name}")
def test_recorded_commands_parse_and_scripts_import(doc):
    blocks, errors = collect(doc)
    for b in blocks:
        if b.kind == "sh" or (b.kind is None and "$ ssao " in b.text):
            text = "\n".join(line[2:] if line.startswith("$ ") else line for line in b.text.splitlines())
            errors += [f"{b.id}: {e}" for e in _parse_errors(text)]
        elif b.kind == "python":
            compile(b.text, b.id, "exec")
            errors += [f"{b.id}: {e}" for e in import_errors(b.text)]
    assert not errors, "\n".join(errors)


def test_makefile_ssao_commands_parse():
    """`make render`, `make quality` (an hour of tracing), `make bench`: their flags exist."""
    cmds = makefile_ssao_commands((ROOT / "Makefile").read_text())
    assert any(c[1] == "compare" for c in cmds), cmds
    errors = [f"`{' '.join(c)}`: {why}" for c in cmds if (why := check_ssao_args(ssao_argv(c), _build_parser))]
    assert not errors, "\n".join(errors)


# --- the machinery itself -------------------------------------------------------------------------
def test_parse_check_catches_a_removed_or_abbreviated_flag():
    assert check_ssao_args(["render", "nave", "--size", "160x120", "-o", "out/x.png"], _build_parser) is None
    assert "no option --no-such-flag" in check_ssao_args(["render", "nave", "--no-such-flag"], _build_parser)
    # argparse would accept the prefix; a doc must name the flag in full
    assert "no option --qual" in check_ssao_args(["render", "nave", "--qual", "high"], _build_parser)
    assert "invalid choice" in check_ssao_args(["render", "nave", "--technique", "nope"], _build_parser)
    assert "invalid choice" in check_ssao_args(["no-such-command"], _build_parser)


def test_shell_commands_split_lines_as_bash_does():
    text = ("# a comment\nssao scenes | head -1   # list\nLP_NUM_THREADS=8 ssao render nave \\\n  --size 8x8 > /dev/null 2>&1"
            "\ncat > out/j.jsonl <<'EOF'\nssao not-a-command\nEOF\nmkdir -p out && python -m ssao info\n")
    assert shell_commands(text) == [["ssao", "scenes"], ["head", "-1"], ["ssao", "render", "nave", "--size", "8x8"],
                                    ["cat"], ["mkdir", "-p", "out"], ["python", "-m", "ssao", "info"]]


def test_collector_reads_markers(tmp_path):
    doc = tmp_path / "d.md"
    doc.write_text("text\n\n<!-- doc-test: skip needs a GPU -->\n```sh\nssao bench\n```\n\n"
                   "<!-- doc-test: display replace '640x480' '16x16' -->\n\n```bash\nssao view --size 640x480\n```\n"
                   "  ```python\n  print(1)\n  ```\n```text\n$ ssao x\n```\n"
                   "<!-- doc-test: skipp typo -->\n```sh\ntrue\n```\n<!-- doc-test: skip -->\n```sh\ntrue\n```\n"
                   "<!-- doc-test: replace 'absent' 'x' -->\n```sh\ntrue\n```\n")
    blocks, errors = collect(doc)
    assert [(b.line, b.kind) for b in blocks] == [(4, "sh"), (10, "sh"), (13, "python"), (16, None), (20, "sh"),
                                                 (24, "sh"), (28, "sh")]
    assert blocks[0].skip == "needs a GPU" and not blocks[0].display
    assert blocks[1].display and blocks[1].runnable_text() == "ssao view --size 16x16\n"
    assert blocks[2].text == "print(1)\n"
    assert len(errors) == 3 and "unknown word 'skipp'" in errors[0] and "needs a reason" in errors[1] \
        and "'absent' is not in the block" in errors[2], errors


def test_a_failing_block_fails(tmp_path):
    from doc_blocks import Block

    bad = Block(tmp_path / "d.md", 1, "sh", "true\nssao render nave --size 8x8 --no-such-flag -o out/x.png\ntrue\n")
    (tmp_path / "out").mkdir()
    proc = run_block(bad, tmp_path, tmp_path)
    assert proc.returncode == 2 and "--no-such-flag" in proc.stdout


def test_import_check_catches_a_renamed_function():
    assert import_errors("from ssao.render.pipeline import Renderer, scene_camera\nimport ssao.images.metrics\n") == []
    assert import_errors("from ssao.render.pipeline import Renderer, no_such_thing\n") == \
        ["line 1: ssao.render.pipeline has no no_such_thing"]
    assert "No module named" in import_errors("import ssao.no_such_module\n")[0]
