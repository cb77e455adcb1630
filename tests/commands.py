"""Running a redyn command in-process, for tests that check the exception it raises."""

from __future__ import annotations


def run_command(argv) -> int:
    """The command run on redyn's real parser, its errors raised (not turned into the
    CLI's one-line message and exit code 2)."""
    from redyn.cli.app import build_parser

    args = build_parser().parse_args(argv)
    return args.func(args)
