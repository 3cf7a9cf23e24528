"""`ssao completion bash|zsh`: a shell completion script made from ssao's own argument parser,
so every subcommand, flag and choice it completes is one the parser accepts."""
from __future__ import annotations

import argparse
import re
from dataclasses import dataclass, field

SHELLS = ("bash", "zsh")
_SAFE = re.compile(r"^[\w.:+,/@%=-]+$")            # a word needing no quoting in either shell
_FOLDER_METAVARS = {"DIR"}
_FILE_METAVARS = {"FILE", "PATH", "OUT", "PNG", "JSON", "MARKDOWN", "PRESET.toml", "JOBS"}


def register(sub) -> None:
    p = sub.add_parser("completion", help="print a bash or zsh completion script",
                       description="Print a completion script for SHELL, made from ssao's own argument parser "
                                   "(subcommands, flags, choices, bundled scenes and named views). bash: "
                                   "`source <(ssao completion bash)` in ~/.bashrc, or save it as "
                                   "~/.local/share/bash-completion/completions/ssao. zsh: `source <(ssao "
                                   "completion zsh)` after compinit in ~/.zshrc, or save it as _ssao in a "
                                   "folder on $fpath.")
    p.add_argument("shell", choices=SHELLS, help="the shell to complete for")
    p.set_defaults(func=run)


@dataclass
class Command:
    """What completes after `ssao NAME`: flags, the values each flag takes, positional words."""

    name: str
    help: str = ""
    flags: dict[str, str] = field(default_factory=dict)        # flag -> its help's first clause
    values: dict[str, tuple] = field(default_factory=dict)     # flag -> ('words', [...]) | ('file',) | ('dir',) | ('any',)
    words: list[str] = field(default_factory=list)             # positional choices / scene names
    files: bool = False                                        # positionals may be files


def _value_kind(action: argparse.Action) -> tuple:
    if action.choices is not None:
        return ("words", [str(c) for c in action.choices])
    metavar = str(action.metavar or "")
    if metavar in _FOLDER_METAVARS:
        return ("dir",)
    if metavar in _FILE_METAVARS or action.dest in ("output", "preset") or action.dest.endswith("_out"):
        return ("file",)
    return ("any",)


def _first_clause(text: str | None) -> str:
    text = re.sub(r"\s+", " ", (text or "").replace("%%", "%")).strip()
    return re.split(r"(?<=[a-z)]);? (?=\()|; |: (?=[a-z])", text, maxsplit=1)[0][:70]


def _scene_words() -> list[str]:
    from ssao.evaluation import views
    from ssao.scene.scene import bundled_scenes

    return list(dict.fromkeys(sorted(bundled_scenes()) + sorted(views.views())))


def commands(parser: argparse.ArgumentParser) -> list[Command]:
    """The top level (name '') and each subcommand, as completion data."""
    out = []
    subs = next((a for a in parser._actions if isinstance(a, argparse._SubParsersAction)), None)
    helps = {c.dest: c.help for c in subs._choices_actions} if subs else {}
    parsers = [("", parser)] + (list(subs.choices.items()) if subs else [])
    for name, p in parsers:
        cmd = Command(name, _first_clause(helps.get(name)))
        for action in p._actions:
            if isinstance(action, argparse._SubParsersAction):
                cmd.words += list(action.choices)
                continue
            if action.option_strings:
                if action.help == argparse.SUPPRESS:
                    continue
                for flag in action.option_strings:
                    cmd.flags[flag] = _first_clause(action.help)
                    if action.nargs != 0:
                        cmd.values[flag] = _value_kind(action)
            elif action.choices is not None:
                cmd.words += [str(c) for c in action.choices]
            elif action.dest in ("scene", "scenes"):
                cmd.words += _scene_words()
                cmd.files = True
            else:
                cmd.files = True
        cmd.words = [w for w in dict.fromkeys(cmd.words) if _SAFE.match(w)]
        out.append(cmd)
    return out


def bash_script(cmds: list[Command]) -> str:
    lines = ["# bash completion for ssao, made by `ssao completion bash` from ssao's argument parser.",
             "# Load it with: source <(ssao completion bash)",
             "_ssao() {",
             '    local cur="${COMP_WORDS[COMP_CWORD]}" prev="" cmd="" i',
             '    (( COMP_CWORD > 0 )) && prev="${COMP_WORDS[COMP_CWORD-1]}"',
             "    for (( i = 1; i < COMP_CWORD; i++ )); do",
             '        case "${COMP_WORDS[i]}" in -*) ;; *) cmd="${COMP_WORDS[i]}"; break ;; esac',
             "    done",
             '    local opts="" words="" files=""',
             '    case "$cmd" in']
    for c in cmds:
        lines.append(f'        {c.name or chr(34) * 2})')
        groups: dict[str, list[str]] = {}
        for flag, kind in c.values.items():
            if kind[0] == "words":
                groups.setdefault("compgen -W " + _bash_word_list(kind[1]), []).append(flag)
            elif kind[0] == "file":
                groups.setdefault("compgen -f", []).append(flag)
            elif kind[0] == "dir":
                groups.setdefault("compgen -d", []).append(flag)
            else:
                groups.setdefault("", []).append(flag)
        if groups:
            lines.append('            case "$prev" in')
            for gen, flags in groups.items():
                action = f'COMPREPLY=($({gen} -- "$cur")); return 0' if gen else "return 0"
                lines.append(f"                {'|'.join(flags)}) {action} ;;")
            lines.append("            esac")
        lines.append(f"            opts={_bash_word_list(c.flags)}")
        lines.append(f"            words={_bash_word_list(c.words)}")
        if c.files:
            lines.append("            files=1")
        lines.append("            ;;")
    lines += ["    esac",
              '    if [[ "$cur" == -* ]]; then',
              '        COMPREPLY=($(compgen -W "$opts" -- "$cur"))',
              "    else",
              '        COMPREPLY=($(compgen -W "$words" -- "$cur"))',
              '        [[ -n "$files" ]] && COMPREPLY+=($(compgen -f -- "$cur"))',
              "    fi",
              "    return 0",
              "}",
              "complete -o filenames -F _ssao ssao",
              ""]
    return "\n".join(lines)


def _bash_word_list(words) -> str:
    return '"' + " ".join(w for w in words if _SAFE.match(w)) + '"'


def _zsh_quote(text: str) -> str:
    return "'" + text.replace("'", "'\\''") + "'"


def _zsh_describe(text: str) -> str:
    return re.sub(r"[\[\]\\`]", "", text).replace(":", " -")


def zsh_script(cmds: list[Command]) -> str:
    top, subs = cmds[0], cmds[1:]
    lines = ["#compdef ssao",
             "# zsh completion for ssao, made by `ssao completion zsh` from ssao's argument parser.",
             "# Load it with: source <(ssao completion zsh)  (after compinit), or save it as _ssao on $fpath.",
             "_ssao_scenes() {",
             f"    _alternative 'scenes:scene:({' '.join(_scene_words())})' 'files:scene file:_files'",
             "}",
             "_ssao() {",
             '    local curcontext="$curcontext" state line',
             "    typeset -A opt_args",
             "    _arguments -C \\"]
    lines += [f"        {_zsh_option(flag, help, top.values.get(flag))} \\" for flag, help in top.flags.items()]
    lines += ["        '1:command:->command' \\",
              "        '*::argument:->argument'",
              "    case $state in",
              "        command)",
              "            local -a commands",
              "            commands=(" + " ".join(_zsh_quote(f"{c.name}:{_zsh_describe(c.help)}") for c in subs) + ")",
              "            _describe -t commands 'ssao command' commands ;;",
              "        argument)",
              "            case $line[1] in"]
    for c in subs:
        specs = [_zsh_option(flag, help, c.values.get(flag)) for flag, help in c.flags.items()]
        if c.words and c.files:
            specs.append("'*:scene:_ssao_scenes'")
        elif c.words:
            specs.append(_zsh_quote(f"*:argument:({' '.join(c.words)})"))
        elif c.files:
            specs.append("'*:file:_files'")
        lines.append(f"                {c.name}) _arguments \\")
        lines += [f"                    {s} \\" for s in specs[:-1]]
        lines.append(f"                    {specs[-1]} ;;" if specs else "                    ;;")
    lines += ["            esac ;;",
              "    esac",
              "}",
              'if [[ "${funcstack[1]}" == _ssao ]]; then _ssao "$@"; else compdef _ssao ssao; fi',
              ""]
    return "\n".join(lines)


def _zsh_option(flag: str, help: str, kind: tuple | None) -> str:
    spec = f"{flag}[{_zsh_describe(help)}]"
    if kind is None:
        return _zsh_quote(spec)
    name = flag.lstrip("-")
    if kind[0] == "words":
        return _zsh_quote(f"{spec}:{name}:({' '.join(w for w in kind[1] if _SAFE.match(w))})")
    if kind[0] == "file":
        return _zsh_quote(f"{spec}:{name}:_files")
    if kind[0] == "dir":
        return _zsh_quote(f"{spec}:{name}:_files -/")
    return _zsh_quote(f"{spec}:{name}: ")


def script(shell: str) -> str:
    from .main import build_parser

    cmds = commands(build_parser())
    return bash_script(cmds) if shell == "bash" else zsh_script(cmds)


def run(args) -> int:
    print(script(args.shell), end="")
    return 0
