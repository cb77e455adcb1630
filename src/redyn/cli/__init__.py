"""The ``redyn`` command line: a thin layer that parses, calls the library, writes files."""

from redyn.cli.app import main

__all__ = ["main"]
