"""The exception hierarchy of redyn, rooted in built-ins.

Every error a user can cause names where it went wrong: the file and the key path
(``actuators.lift.stroke``), the time of a simulation, the row of a measurement. The
command line prints the message and exits with a non-zero code, without a traceback.
"""

from __future__ import annotations


class RedynError(Exception):
    """Base class of every error redyn raises on purpose."""


class ModelFileError(RedynError, ValueError):
    """A model file is unreadable or describes an impossible machine.

    ``path`` is the file, ``field`` the dotted key path inside it (or ``None``).
    """

    def __init__(self, message: str, path: str | None = None, field: str | None = None):
        self.path, self.field, self.reason = path, field, message
        where = ", ".join(p for p in (path, f"field '{field}'" if field else None) if p)
        super().__init__(f"{where}: {message}" if where else message)


class ExpressionError(RedynError, ValueError):
    """A user-supplied expression cannot be parsed or uses something not allowed."""


class InputError(RedynError, ValueError):
    """A simulation input (valve signal, duration, initial state, table) is invalid.

    ``argument``: the Python argument at fault (``"output_period"``), or None; the
    command line names its option (``--output-period``) from it (cli/common.py).
    """

    def __init__(self, message: str = "", argument: str | None = None):
        self.argument = argument
        super().__init__(message)


class SingularConfigurationError(RedynError, ArithmeticError):
    """The mechanism is at (or numerically near) a singular configuration.

    ``q`` holds the joint coordinates at which it happened, when known.
    """

    def __init__(self, message: str, q=None):
        self.q = q
        super().__init__(message)


class UnreachableError(SingularConfigurationError):
    """Cylinder lengths outside the workspace: a loop cannot close there (the workspace
    boundary is where J becomes singular)."""


class MeasurementError(RedynError, ValueError):
    """A measurement file is unreadable or has a defect (columns, time, units, gaps)."""


class SimulationError(RedynError, RuntimeError):
    """The integrator failed; ``t`` is the time reached, ``result`` holds what was computed."""

    def __init__(self, message: str, t: float | None = None, state=None, result=None):
        self.t, self.state, self.result = t, state, result
        super().__init__(message)


class RedynWarning(UserWarning):
    """Base class of the warnings redyn gives on purpose (in its own words, once)."""


class ToggleWarning(RedynWarning):
    """A toggle lies inside a coordinate's declared range (``mechanics/toggles.py``)."""


class OutputExistsError(RedynError, FileExistsError):
    """Output files exist and overwriting was not asked for; ``paths`` lists them."""

    def __init__(self, paths):
        from pathlib import Path

        self.paths = [Path(p) for p in paths]
        super().__init__(f"output exists: {', '.join(str(p) for p in self.paths)}; choose "
                         "another output folder or pass --force (overwrite=True)")


class OutputError(RedynError, OSError):
    """An output cannot be written where it was asked for (a file where a folder should
    be, no permission, a full disk); the message names the path."""


def refuse_existing(paths, overwrite: bool) -> None:
    """Raise OutputExistsError if any of ``paths`` exists and ``overwrite`` is false."""
    from pathlib import Path

    existing = [p for p in paths if Path(p).exists()]
    if existing and not overwrite:
        raise OutputExistsError(existing)
