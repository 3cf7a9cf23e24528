"""The code blocks of README.md and docs/*.md, as tests/test_docs.py runs them.

A fenced block whose info string is `sh`, `bash` or `python` runs as written. An HTML comment
right before its fence changes that (README.md, "Docs are tested"):

    <!-- doc-test: skip REASON -->                  not run (ssao lines still parsed)
    <!-- doc-test: display -->                      run under a private Xvfb
    <!-- doc-test: replace 'OLD' 'NEW' ... -->      run with OLD replaced by NEW
"""
from __future__ import annotations

import argparse
import contextlib
import io
import re
import shlex
from dataclasses import dataclass, field
from pathlib import Path

RUN_LANGS = {"sh": "sh", "bash": "sh", "shell": "sh", "python": "python", "py": "python"}
MARKER = re.compile(r"^\s*<!--\s*doc-test:(.*?)-->\s*$")
FENCE = re.compile(r"^(\s*)(`{3,}|~{3,})\s*([\w+-]*)[^`]*$")


@dataclass
class Block:
    """One fenced code block of a doc file."""

    doc: Path
    line: int                 # 1-based line of the opening fence
    lang: str                 # the info string's first word ('' for a bare fence)
    text: str                 # the content, the fence's indentation removed
    skip: str | None = None   # the reason, where marked skip
    display: bool = False
    replace: list[tuple[str, str]] = field(default_factory=list)

    @property
    def kind(self) -> str | None:
        """'sh', 'python', or None for a block that is never run (text, glsl, ...)."""
        return RUN_LANGS.get(self.lang)

    @property
    def id(self) -> str:
        return f"{self.doc.name}:{self.line}"

    def runnable_text(self) -> str:
        text = self.text
        for old, new in self.replace:
            text = text.replace(old, new)
        return text


def parse_marker(body: str) -> tuple[dict, list[str]]:
    """The words of one `doc-test:` comment: ({'skip': reason, 'display': bool, 'replace': [...]}, errors)."""
    out: dict = {"skip": None, "display": False, "replace": []}
    errors: list[str] = []
    body = body.strip()
    first, _, rest = body.partition(" ")
    if first == "skip":
        reason = rest.strip()
        if not reason:
            errors.append("`skip` needs a reason: <!-- doc-test: skip needs a GPU -->")
        out["skip"] = reason or None
        return out, errors
    try:
        words = shlex.split(body)
    except ValueError as exc:
        return out, [f"unreadable marker ({exc})"]
    i = 0
    while i < len(words):
        w = words[i]
        if w == "display":
            out["display"] = True
            i += 1
        elif w == "replace":
            if len(words) - i < 3:
                errors.append("`replace` takes two quoted texts: replace 'OLD' 'NEW'")
                break
            out["replace"].append((words[i + 1], words[i + 2]))
            i += 3
        else:
            errors.append(f"unknown word {w!r} (known: skip REASON, display, replace 'OLD' 'NEW')")
            break
    if not body:
        errors.append("empty marker")
    return out, errors


def collect(doc: Path) -> tuple[list[Block], list[str]]:
    """Every fenced block of `doc` with its marker, and the marker errors found ("FILE:LINE: ...")."""
    lines = doc.read_text(encoding="utf-8").splitlines()
    blocks: list[Block] = []
    errors: list[str] = []
    pending: tuple[int, dict] | None = None    # a marker waiting for its fence
    i = 0
    while i < len(lines):
        line = lines[i]
        m = MARKER.match(line)
        if m:
            if pending:
                errors.append(f"{doc.name}:{pending[0]}: marker not followed by a code block")
            marker, errs = parse_marker(m.group(1))
            errors += [f"{doc.name}:{i + 1}: {e}" for e in errs]
            pending = (i + 1, marker)
            i += 1
            continue
        f = FENCE.match(line)
        if not f:
            if line.strip() and pending:
                errors.append(f"{doc.name}:{pending[0]}: marker not followed by a code block")
                pending = None
            i += 1
            continue
        indent, fence, lang = f.group(1), f.group(2), f.group(3).lower()
        body: list[str] = []
        j = i + 1
        while j < len(lines):
            close = lines[j].strip()
            if close.startswith(fence[0] * len(fence)) and not close.strip(fence[0]):
                break
            body.append(lines[j][len(indent):] if lines[j].startswith(indent) else lines[j].lstrip())
            j += 1
        else:
            errors.append(f"{doc.name}:{i + 1}: code block never closed")
        block = Block(doc, i + 1, lang, "\n".join(body) + "\n")
        if pending:
            marker = pending[1]
            block.skip, block.display, block.replace = marker["skip"], marker["display"], marker["replace"]
            if block.kind is None:
                errors.append(f"{doc.name}:{pending[0]}: marker on a `{lang or 'bare'}` block, which is never run")
            for old, _ in block.replace:
                if old not in block.text:
                    errors.append(f"{doc.name}:{pending[0]}: replace: {old!r} is not in the block")
            pending = None
        blocks.append(block)
        i = j + 1
    if pending:
        errors.append(f"{doc.name}:{pending[0]}: marker not followed by a code block")
    return blocks, errors


# --- checking ssao command lines without running them -------------------------------------------
_ASSIGN = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*=")
_OPERATORS = {"|", "||", "&&", ";", "&", "(", ")"}


def shell_commands(text: str) -> list[list[str]]:
    """The simple commands of a shell text as argv lists (comments dropped, continuations joined,
    `VAR=value` prefixes and redirections removed). Heredoc bodies are skipped."""
    commands: list[list[str]] = []
    joined = re.sub(r"\\\n", " ", text)
    heredoc: str | None = None
    for line in joined.splitlines():
        if heredoc is not None:
            if line.strip() == heredoc:
                heredoc = None
            continue
        h = re.search(r"<<-?\s*['\"]?(\w+)['\"]?", line)
        if h:
            heredoc = h.group(1)
            line = line[:h.start()]
        lex = shlex.shlex(line, posix=True, punctuation_chars=True)
        lex.whitespace_split = True
        try:
            tokens = list(lex)
        except ValueError:
            continue
        cmd: list[str] = []
        skip_next = False
        for tok in tokens:
            if skip_next:
                skip_next = False
                continue
            if tok in _OPERATORS:
                if cmd:
                    commands.append(cmd)
                cmd = []
            elif set(tok) <= set("<>&") and tok:
                skip_next = True    # the redirection's target
                if cmd and cmd[-1].isdigit():
                    cmd.pop()
            elif not cmd and _ASSIGN.match(tok):
                continue
            else:
                cmd.append(tok)
        if cmd:
            commands.append(cmd)
    return commands


def ssao_argv(cmd: list[str]) -> list[str] | None:
    """The arguments of an ssao invocation (`ssao ...`, `python -m ssao ...`), else None."""
    if cmd and cmd[0] == "ssao":
        return cmd[1:]
    if len(cmd) >= 3 and cmd[0] in ("python", "python3") and cmd[1:3] == ["-m", "ssao"]:
        return cmd[3:]
    return None


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def all_parsers(parser: argparse.ArgumentParser, prefix: str = "ssao"):
    """(command path, parser) for ssao and every subcommand, depth first."""
    yield prefix, parser
    for name, sub in _subparsers(parser).items():
        yield from all_parsers(sub, f"{prefix} {name}")


def check_ssao_args(argv: list[str], build_parser) -> str | None:
    """None when `ssao ARGV` parses (nothing runs), else the reason it does not.

    Every `--flag` must be an option's full name: argparse's prefix matching would let a doc's
    `--spp` pass after the flag was renamed."""
    parser = build_parser()
    # the parser whose options a token belongs to: follow the subcommand names
    current, path = parser, "ssao"
    for tok in argv:
        if tok == "--":
            break
        if tok.startswith("--"):
            name = tok.split("=", 1)[0]
            if name not in current._option_string_actions:
                return f"`{path}` has no option {name}"
            continue
        subs = _subparsers(current)
        if tok in subs:
            current, path = subs[tok], f"{path} {tok}"
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            parser.parse_args(argv)
        except SystemExit as exc:
            if exc.code not in (0, None):
                return err.getvalue().strip() or f"exit {exc.code}"
    return None


def import_errors(source: str) -> list[str]:
    """The `import ssao...` / `from ssao... import NAME` lines of a python text that no longer
    resolve (a cheap check of a block too long to run: renamed modules and functions fail)."""
    import ast
    import importlib

    errors = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0 and \
                node.module.split(".")[0] == "ssao":
            try:
                mod = importlib.import_module(node.module)
            except ImportError as exc:
                errors.append(f"line {node.lineno}: {exc}")
                continue
            for alias in node.names:
                if alias.name != "*" and not hasattr(mod, alias.name):
                    try:
                        importlib.import_module(f"{node.module}.{alias.name}")
                    except ImportError:
                        errors.append(f"line {node.lineno}: {node.module} has no {alias.name}")
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "ssao":
                    try:
                        importlib.import_module(alias.name)
                    except ImportError as exc:
                        errors.append(f"line {node.lineno}: {exc}")
    return errors


def makefile_ssao_commands(text: str) -> list[list[str]]:
    """The ssao invocations of a Makefile's recipes and variables (`$(BIN)/ssao ...`)."""
    joined = re.sub(r"\\\n", " ", text)
    out = []
    for line in joined.splitlines():
        if "/ssao " not in line:
            continue
        line = re.sub(r"\$\(\w+\)/ssao ", "ssao ", line.strip().lstrip("@"))
        head = line.split("ssao ", 1)[0]
        if "=" in head:  # VAR = ssao ...
            line = line[line.index("ssao "):]
        out += [cmd for cmd in shell_commands(line) if ssao_argv(cmd) is not None]
    return out
