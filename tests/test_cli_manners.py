"""The CLI's Unix manners: a closed stdout ends quietly, --version, did-you-mean suggestions,
--debug, and shell completion made from the parser."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

SSAO = [sys.executable, "-m", "ssao"]


def _closed_pipe():
    """A pipe's write end whose reader has already gone: every write fails with EPIPE."""
    r, w = os.pipe()
    os.close(r)
    return w


@pytest.mark.parametrize("args", [("scenes",), ("models",), ("--debug", "scenes"), ("completion", "bash")])
def test_closed_stdout_ends_quietly_with_the_sigpipe_status(args):
    w = _closed_pipe()
    try:
        r = subprocess.run([*SSAO, *args], stdout=w, stderr=subprocess.PIPE, text=True, timeout=120)
    finally:
        os.close(w)
    assert r.stderr == "" and r.returncode == 128 + 13, (r.returncode, r.stderr)


def test_piped_into_head_is_quiet_and_the_pipeline_succeeds(tmp_path):
    bin_dir = Path(sys.executable).parent
    r = subprocess.run(["bash", "-c", "ssao scenes | head -1; echo \"status ${PIPESTATUS[1]}\""], text=True,
                       capture_output=True, timeout=120, env={**os.environ, "PATH": f"{bin_dir}:{os.environ['PATH']}"})
    assert r.stderr == "", r.stderr
    first, status = r.stdout.splitlines()
    assert first.startswith("nave ") and status == "status 0"


def test_a_broken_pipe_that_is_not_stdout_is_still_an_internal_error(cli, monkeypatch):
    from ssao.cli import scenes_cmd

    def boom(args):
        raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(scenes_cmd, "run", boom)
    rc, _, err = cli("scenes")
    assert rc == 1 and "internal error: BrokenPipeError" in err


def test_version_short_and_long():
    from importlib import metadata

    version = metadata.version("ssao")
    r = subprocess.run([*SSAO, "--version"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout == f"ssao {version}\n"
    long = subprocess.run([*SSAO, "version"], capture_output=True, text=True, timeout=120)
    info = subprocess.run([*SSAO, "info"], capture_output=True, text=True, timeout=120)
    assert long.returncode == 0 and long.stdout.splitlines()[0] == f"ssao {version}"
    renderer = next(line for line in info.stdout.splitlines() if line.startswith("renderer "))
    assert renderer.split(None, 1)[1] in long.stdout  # the GL renderer, as `ssao info` prints it
    assert "numpy " in long.stdout and "moderngl " in long.stdout


@pytest.mark.parametrize("args, line", [
    (("render", "nave", "--szie", "1x1"),
     "error: ssao render: unrecognized arguments: --szie 1x1; did you mean --size?"),
    (("render", "nave", "--size=1x1", "--qualty=high"),
     "error: ssao render: unrecognized arguments: --qualty=high; did you mean --quality?"),
    (("compare", "room", "--spp", "8", "--eval-sett"),
     "error: ssao compare: unrecognized arguments: --eval-sett; did you mean --eval-set?"),
    (("rendr", "nave"), "did you mean 'render'?"),
    (("render", "nave", "--technique", "bitmsk"), "error: ssao render: argument --technique: invalid choice: "
                                                  "'bitmsk' (choose from"),
    (("render", "nave", "--technique", "bitmsk"), "; did you mean 'bitmask'?"),
    (("--verison",), "error: ssao: unrecognized arguments: --verison; did you mean --version?"),
    (("scenes", "--bogus"), "error: ssao scenes: unrecognized arguments: --bogus"),
])
def test_misspellings_get_a_suggestion_naming_the_subcommand(cli, args, line):
    rc, out, err = cli(*args)
    assert rc == 2 and out == "" and len(err.splitlines()) == 1 and line in err, err


def test_no_suggestion_when_nothing_is_close(cli):
    rc, _, err = cli("scenes", "--zzzzzz")
    assert rc == 2 and "did you mean" not in err


def test_debug_shows_the_traceback_without_suggesting_itself(cli, monkeypatch):
    from ssao.cli import scenes_cmd

    def boom(args):
        raise RuntimeError("simulated bug")

    monkeypatch.setattr(scenes_cmd, "run", boom)
    rc, _, err = cli("scenes")
    assert rc == 1 and "rerun with --debug" in err and "Traceback" not in err
    for args in (("--debug", "scenes"), ("scenes", "--debug")):  # anywhere on the line, as the hint implies
        rc, _, err = cli(*args)
        assert rc == 1 and "Traceback (most recent call last)" in err and "RuntimeError: simulated bug" in err
        assert "rerun with --debug" not in err, err


# --- completion ---------------------------------------------------------------------------------
def _script(shell, tmp_path) -> Path:
    r = subprocess.run([*SSAO, "completion", shell], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stderr == "", r.stderr
    path = tmp_path / f"ssao.{shell}"
    path.write_text(r.stdout)
    return path


def _bash_complete(script: Path, line: str) -> list[str]:
    """What `ssao` completes for `line` (the word under the cursor is the last one)."""
    prog = ('source "$1"; read -ra COMP_WORDS <<< "$2"; [[ "$2" == *" " ]] && COMP_WORDS+=("");'
            'COMP_CWORD=$(( ${#COMP_WORDS[@]} - 1 )); _ssao; printf "%s\\n" "${COMPREPLY[@]}"')
    r = subprocess.run(["bash", "-c", prog, "_", str(script), line], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stderr == "", r.stderr
    return r.stdout.split()


def test_bash_completion_completes_subcommands_flags_and_choices(tmp_path):
    from ssao.cli.main import build_parser
    from ssao.render.settings import TECHNIQUES

    script = _script("bash", tmp_path)
    r = subprocess.run(["bash", "-n", str(script)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert subprocess.run(["bash", "-c", 'source "$1" && complete -p ssao', "_", str(script)],
                          capture_output=True, text=True, timeout=60).stdout.strip() == "complete -o filenames -F _ssao ssao"
    assert _bash_complete(script, "ssao ren") == ["render"]
    assert sorted(_bash_complete(script, "ssao co")) == ["compare", "completion"]
    assert _bash_complete(script, "ssao render nave --si") == ["--size"]
    assert _bash_complete(script, "ssao render nave --technique ") == list(TECHNIQUES)
    assert _bash_complete(script, "ssao completion ") == ["bash", "zsh"]
    assert "room" in _bash_complete(script, "ssao render r")
    assert "--eval-set" in _bash_complete(script, "ssao compare --e")
    # every subcommand and every flag of `ssao render` is offered: the script is the parser's
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    assert set(_bash_complete(script, "ssao ")) == set(sub.choices)
    render_flags = {o for o in sub.choices["render"]._option_string_actions if o.startswith("--")}
    assert set(_bash_complete(script, "ssao render --")) == render_flags


@pytest.mark.needs_system("zsh")
def test_zsh_completion_completes_subcommands_flags_and_choices(tmp_path):
    script = _script("zsh", tmp_path)
    r = subprocess.run(["zsh", "-n", str(script)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    # a real interactive zsh on a pseudo-terminal (zpty): type, press Tab, wait for the completed word
    driver = tmp_path / "drive.zsh"
    driver.write_text(f"""zmodload zsh/zpty
zpty z 'zsh -f -i'
zpty -w z 'PS1="> "; autoload -U compinit; compinit -u -D; source {script}; ssao() {{ :; }}; echo REA""DY'
zpty -r z line '*READY*'
for typed want in 'ssao ren' 'render' 'ssao render nave --si' '--size' 'ssao render --technique bitm' 'bitmask' \\
                  'ssao completion z' 'zsh'; do
    zpty -w -n z "$typed"$'\\t'
    zpty -r z out "*$want*" && print -r -- "completed $want"
    zpty -w -n z $'\\C-u'
done
zpty -d z
""")
    r = subprocess.run(["zsh", "-f", str(driver)], capture_output=True, text=True, timeout=120,
                       env={**os.environ, "HOME": str(tmp_path)})
    assert r.stdout.split("\n")[:4] == ["completed render", "completed --size", "completed bitmask", "completed zsh"], \
        (r.stdout[-2000:], r.stderr[-2000:])


def test_version_without_a_gl_driver_still_answers(cli, monkeypatch):
    from ssao.render import context
    from ssao.errors import UserError

    def no_gl(*a, **k):
        raise UserError("no GL driver: install libegl1")

    monkeypatch.setattr(context, "create_context", no_gl)
    rc, out, err = cli("version")
    assert rc == 0 and err == "" and out.startswith("ssao ")
    assert "gl            unavailable: no GL driver: install libegl1" in out


def test_a_plain_render_imports_only_what_it_uses(tmp_path):
    """A command-line render pays for every module it imports (BENCHMARKS.md, issue 21: ssao
    render end to end): none of these are needed to render a bundled scene to a PNG."""
    unused = ("importlib.metadata", "PIL", "numpy.ma", "ssao.evaluation.compare", "ssao.evaluation.reference",
              "xml.etree.ElementTree", "zipfile")
    code = ("import sys\nfrom ssao.cli.main import main\n"
            f"code = main(['render', 'room', '--size', '32x24', '-o', {str(tmp_path / 'r.png')!r}])\n"
            f"print(code, sorted(m for m in {unused!r} if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "0 []", r.stdout
