"""The ``redyn`` command line: a thin layer that parses, calls the library, writes files."""

from redyn.cli.main import main

__all__ = ["main"]
