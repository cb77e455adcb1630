"""Running a redyn command in-process: ``run_command`` for tests that check the exception
it raises, ``run_cli`` for tests that check what a user sees (exit code, stdout, stderr)
without the seconds of a fresh interpreter per command."""

from __future__ import annotations

import contextlib
import io
import os
import traceback
from dataclasses import dataclass


@dataclass
class Completed:
    """What ``subprocess.run(["python", "-m", "redyn", ...])`` would return."""

    returncode: int
    stdout: str
    stderr: str


def run_cli(*argv, cwd) -> Completed:
    """``redyn ARGV`` run in ``cwd`` by the CLI's own ``main``, as ``python -m redyn`` runs
    it: an argparse exit gives its code, an exception escaping ``main`` (``--traceback``)
    its traceback on stderr and exit code 1."""
    from redyn.cli.app import main

    out, err, here = io.StringIO(), io.StringIO(), os.getcwd()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            os.chdir(cwd)
            code = main(list(argv))
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
        except Exception:          # noqa: BLE001 (what the interpreter prints and returns)
            traceback.print_exc()
            code = 1
        finally:
            os.chdir(here)
    return Completed(code, out.getvalue(), err.getvalue())


def run_command(argv) -> int:
    """The command run on redyn's real parser, its errors raised (not turned into the
    CLI's one-line message and exit code 2)."""
    from redyn.cli.app import build_parser

    args = build_parser().parse_args(argv)
    return args.func(args)
