"""Helpers shared by the command-line subcommands: progress bars, output checks."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from redyn.errors import RedynError, refuse_existing
from redyn.io.files import output_folder


class Progress:
    """A one-line progress bar on stderr, shown only once work has taken over a second."""

    def __init__(self, label: str):
        self.label, self.start, self.shown = label, time.perf_counter(), False
        self.fraction, self.text = 0.0, ""

    def __call__(self, fraction: float) -> None:
        self.fraction = fraction
        if not self.shown and time.perf_counter() - self.start < 1.0:
            return
        self.shown = True
        bar = "#" * int(30 * fraction)
        line = f"{self.label} [{bar:30s}] {100 * fraction:5.1f}%"
        if self.text:        # padded: a shorter note overwrites a longer one
            line = f"{line} {self.text}"[:110].ljust(110)
        print(f"\r{line}", end="", file=sys.stderr, flush=True)
        if fraction >= 1:
            print(file=sys.stderr)

    def note(self, text: str) -> None:
        """Show ``text`` (the stage, how far) after the bar from now on."""
        self.text = text
        if self.fraction < 1:
            self(self.fraction)


def out_option(text: str) -> str:
    """The argparse ``type`` of every ``--out`` option: the path as given, refusing an
    empty (or blank) one, which ``Path('')`` would silently turn into the current folder
    or a command into its default name."""
    if not text.strip():
        import argparse

        raise argparse.ArgumentTypeError("needs a file or folder name, got an empty string")
    return text


def check_free(paths, force: bool) -> None:
    """Before any long work: the folders of ``paths`` exist or can be made, and no path
    exists unless --force was given."""
    for folder in dict.fromkeys(Path(p).parent for p in paths):
        output_folder(folder)
    refuse_existing(paths, force)


def name_expressions(specs, option: str) -> dict[str, str]:
    """``NAME=EXPR`` options (``--input``, ``--reference``, ...) as {name: expression};
    the expressions are parsed later, by the library (redyn/expr.py)."""
    out = {}
    for spec in specs or []:
        name, sep, expr = spec.partition("=")
        if not sep or not name.strip():
            raise RedynError(f"{option} needs NAME=EXPR, got '{spec}'")
        add_once(out, name.strip(), expr, option)
    return out


def name_numbers(specs, option: str = "--param") -> dict[str, float]:
    """``NAME=NUMBER`` options (``--param``, SI) as {name: number}; names and values are
    checked later, by the library (``HydraulicSystem.parameter_vector``)."""
    out = {}
    for spec in specs or []:
        name, sep, value = spec.partition("=")
        try:
            number = float(value)
        except ValueError:
            sep = ""
        if not sep or not name.strip():
            raise RedynError(f"{option} needs NAME=NUMBER (SI), got '{spec}'")
        add_once(out, name.strip(), number, option)
    return out


def add_once(out: dict, name: str, value, option: str) -> None:
    """``out[name] = value`` for a repeatable ``NAME=...`` option, refusing a name given
    twice (the later would silently replace the earlier)."""
    if name in out:
        raise RedynError(f"{option} {name} is given twice ('{out[name]}' and '{value}'); "
                         "give each name once")
    out[name] = value


def named_option(parser, argv, exc) -> str:
    """The message of ``exc`` with the command-line option of its Python argument
    (``InputError.argument``: "output_period") named in front ("--output-period: the
    output period must be ..."), found among the options of the subcommand ``argv`` ran
    (argparse's dest); the message unchanged where there is none."""
    argument = getattr(exc, "argument", None)
    if argument is None:
        return str(exc)
    for action in _command_parser(parser, argv)._actions:
        if action.dest == argument and action.option_strings:
            return f"{action.option_strings[-1]}: {exc}"
    return str(exc)


def _command_parser(parser, argv):
    """The (sub)parser of the subcommand named in argv (the innermost, "model show")."""
    import argparse

    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for word in argv:
                if word in action.choices:
                    return _command_parser(action.choices[word], argv[argv.index(word) + 1:])
    return parser


def brake_line(result) -> str | None:
    """The swing brake's switches of a run, one line ("  swing brake: engaged at 0 s,
    released at 3 s, ..."), or None without a switched brake."""
    b = result.brake
    if not b:
        return None
    events = ", ".join(f"{state} at {t:.4g} s" for t, state, _ in b["events"]) or "no switch"
    return f"  {b['drive']} brake: {events}"
