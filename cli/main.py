"""`ssao`: subcommand dispatch, exit codes and error reporting.

Exit codes: 0 success; 2 bad input (one `error:` line on stderr); 1 internal error
(`--debug` shows the traceback); 130 interrupted; 141 stdout closed by its reader (as a tool
killed by SIGPIPE), with no message. `ssao diff` has its own codes."""
from __future__ import annotations

import argparse
import signal
import sys

COMMANDS = ("render", "info", "scenes", "diff")


class _Terminated(BaseException):
    """SIGTERM, raised like KeyboardInterrupt so temporary outputs are cleaned up."""


def _on_sigterm(signum, frame):
    raise _Terminated()


class _Parser(argparse.ArgumentParser):
    """Usage errors are bad input too: one `error:` line and exit 2 (`--help` shows usage), naming
    the subcommand and, for a misspelled flag, subcommand or choice, the closest valid one."""

    def error(self, message):
        print(f"error: {self.prog}: {message}{_choice_hint(message)}", file=sys.stderr)
        sys.exit(2)

    def parse_args(self, args=None, namespace=None):
        ns, extras = self.parse_known_args(args, namespace)
        if extras:
            # the subcommand's parser reports them, with its name and its own flags
            target = command_parser(self, ns)
            target.error(f"unrecognized arguments: {' '.join(extras)}{_flag_hint(target, extras)}")
        return ns


def command_parser(parser: argparse.ArgumentParser, ns) -> argparse.ArgumentParser:
    """The parser of the (sub)command that `ns` was parsed for."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            name = getattr(ns, action.dest, None)
            if name in action.choices:
                return command_parser(action.choices[name], ns)
    return parser


def _closest(word: str, options) -> str | None:
    import difflib

    found = difflib.get_close_matches(word, list(options), n=1, cutoff=0.6)
    return found[0] if found else None


def _flag_hint(parser: argparse.ArgumentParser, extras: list[str]) -> str:
    flags = [o for o in parser._option_string_actions if o.startswith("--")]
    hints = []
    for tok in extras:
        if tok.startswith("--"):
            near = _closest(tok.split("=", 1)[0], flags)
            if near:
                hints.append(near)
    return f"; did you mean {' and '.join(hints)}?" if hints else ""


def _choice_hint(message: str) -> str:
    import re

    m = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
    if not m:
        return ""
    choices = [c.strip().strip("'") for c in m.group(2).split(",")]
    near = _closest(m.group(1), choices)
    return f"; did you mean '{near}'?" if near else ""


def _strip_debug(argv: list[str]) -> tuple[list[str], bool]:
    """--debug is accepted anywhere before `--` (the error line says to rerun with it)."""
    end = argv.index("--") if "--" in argv else len(argv)
    debug = "--debug" in argv[:end]
    return [a for i, a in enumerate(argv) if not (a == "--debug" and i < end)], debug


def _stdout_closed() -> bool:
    """Whether stdout is a pipe or socket whose reader has gone (`ssao scenes | head -1`)."""
    import select

    try:
        poller = select.poll()
        poller.register(sys.stdout.fileno(), select.POLLOUT)
        return any(ev & (select.POLLERR | select.POLLHUP) for _, ev in poller.poll(0))
    except (AttributeError, OSError, ValueError):
        return False


def _quiet_stdout() -> None:
    """Point stdout at /dev/null, so that the interpreter's final flush does not fail again."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (AttributeError, OSError, ValueError):
        pass


class _Version(argparse.Action):
    """--version: the installed version, looked up only when asked (importlib.metadata is slow
    to import, and every command would pay for it)."""

    def __call__(self, parser, namespace, values, option_string=None):
        from ssao.version import ssao_version

        print(f"ssao {ssao_version()}")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    from . import completion_cmd, diff_cmd, info_cmd, render_cmd, scenes_cmd, version_cmd

    parser = _Parser(
        prog="ssao",
        description="Horizon-based screen-space ambient occlusion (Bavoil & Sainz 2008) for glTF scenes, headless.",
    )
    parser.add_argument("--debug", action="store_true",
                        help="show the traceback of an internal error (anywhere on the command line)")
    parser.add_argument("--version", action=_Version, nargs=0,
                        help="print ssao's version and exit (`ssao version`: with the GL renderer)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for mod in (render_cmd, info_cmd, scenes_cmd, diff_cmd, version_cmd, completion_cmd):
        mod.register(sub)
    for extra in ("watch_cmd", "bench_cmd", "reference_cmd", "compare_cmd", "batch_cmd", "view_cmd", "models_cmd",
                  "tune_cmd"):
        try:
            mod = __import__(f"ssao.cli.{extra}", fromlist=["register"])
        except ImportError:
            continue
        mod.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    from ssao.errors import UserError

    argv, debug = _strip_debug(sys.argv[1:] if argv is None else list(argv))
    signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            parser.print_help()
            return 2
        code = int(args.func(args) or 0)
        sys.stdout.flush()  # here, so that a closed pipe is reported as one, not at exit
        return code
    except BrokenPipeError:
        if not _stdout_closed():
            return _internal_error(debug)
        # The reader of stdout has gone: stop quietly with the status of a tool killed by SIGPIPE
        # (what `cat` or `seq` give in a pipeline), having cleaned up as for any error.
        _quiet_stdout()
        return 128 + signal.SIGPIPE
    except UserError as exc:
        print(f"error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}", file=sys.stderr)
        for extra in str(exc).splitlines()[1:]:
            print(f"  {extra}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, _Terminated):
        print("error: interrupted", file=sys.stderr)
        return 130
    except SystemExit as exc:  # argparse usage errors exit 2 already
        return int(exc.code or 0) if isinstance(exc.code, int) else 2
    except Exception:  # internal error
        return _internal_error(debug)


def _internal_error(debug: bool) -> int:
    """Exit 1 for the exception being handled: its traceback with --debug, else one line."""
    exc = sys.exc_info()[1]
    if debug:
        import traceback

        traceback.print_exc()
    msg = str(exc).splitlines()[0] if str(exc) else ""
    hint = "" if debug else " (rerun with --debug for the traceback)"
    print(f"error: internal error: {type(exc).__name__}: {msg}{hint}", file=sys.stderr)
    return 1
