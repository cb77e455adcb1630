"""The fuzz suite's harness (issue 23, point 7): a case, how it runs, how its outcome is
classified.

A ``Case`` runs one hostile input — a command line (in-process, or in a fresh interpreter
with a memory limit for every size that may allocate without bound: an in-process case
cannot be stopped inside C code, and one such sweep grew a test process to 23 GB) or an
API call — within a time limit and classifies what a user got:

* ``clean``: a located error (exit 2 with one ``redyn: error:`` line, or argparse's usage
  error; a RedynError from the API) naming what the case says it must name;
* ``success``: it worked and every number it printed or wrote is finite;
* bad: ``traceback`` (exit 1, an exception other than redyn's, a crash or MemoryError),
  ``hang`` (over the limit), ``non-finite`` (nan or inf printed, written or returned),
  ``garbage`` (accepted what must be refused), ``unclear`` (an error that does not name
  the option, field or value), ``noisy`` (a success with a warning from redyn or CasADi).
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import signal
import subprocess
import sys
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from commands import run_cli

GOOD = ("clean", "success")
BAD = ("traceback", "hang", "non-finite", "garbage", "unclear", "noisy")
CLASSES = GOOD + BAD
LONG = os.environ.get("REDYN_FUZZ") == "long"
#: Seconds a case may take (in-process and in a subprocess) before it counts as a hang.
LIMIT = 60.0 if LONG else 20.0
#: Address-space limit of a subprocess case (bytes): an unbounded allocation fails there.
MEMORY = 3 * 2**30
NUMBER = re.compile(r"(?<![\w.])[-+]?(nan|inf|infinity)(?![\w])", re.IGNORECASE)


@dataclass(frozen=True)
class Outcome:
    """kind: "ok", "error" (a located refusal), "traceback", "hang"; text: what was shown;
    values: numbers returned (API) to be checked finite; noise: warnings shown."""

    kind: str
    text: str = ""
    values: tuple = ()
    noise: tuple = ()


@dataclass(frozen=True)
class Case:
    """One hostile input. expect: "error" (must be refused), "success", "either"; names:
    any of these must appear in a refusal (lower case); owner: the part of redyn whose
    surface it is (reported by ``fuzz_report``); heavy: a fresh interpreter, left out of
    the CI sample."""

    family: str
    label: str
    run: Callable[[], Outcome] = field(compare=False, repr=False)
    expect: str = "either"
    names: tuple = ()
    owner: str | None = None
    heavy: bool = False

    @property
    def id(self) -> str:
        return f"{self.family}: {self.label}"


class _Hang(BaseException):
    pass


@contextlib.contextmanager
def time_limit(seconds: float):
    """Raise _Hang in the main thread after ``seconds`` (SIGALRM; elsewhere no limit)."""
    usable = hasattr(signal, "setitimer") and _main_thread()
    if usable:
        def alarm(*_):
            raise _Hang()
        old = signal.signal(signal.SIGALRM, alarm)
        signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        if usable:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old)


def _main_thread() -> bool:
    import threading
    return threading.current_thread() is threading.main_thread()


def _noise(caught) -> tuple:
    return tuple(str(w.message)[:200] for w in caught
                 if "redyn" in str(w.filename) or issubclass(w.category, FutureWarning))


def cli(*argv, cwd=None, files=()) -> Outcome:
    """``redyn ARGV`` in-process (``commands.run_cli``) in ``cwd`` (a new folder): its
    outcome, with the CSV and text files it wrote (``files``: globs) read for nan/inf."""
    cwd = Path(cwd or tempfile.mkdtemp(prefix="fuzz-"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            with time_limit(LIMIT):
                done = run_cli(*argv, cwd=cwd)
        except _Hang:
            return Outcome("hang", f"over {LIMIT:g} s")
    text = done.stdout + done.stderr
    if done.returncode == 0:
        written = "".join(p.read_text(errors="replace") for g in files for p in cwd.rglob(g)
                          if p.is_file() and p.stat().st_size < 5e6)
        return Outcome("ok", text + written, noise=_noise(caught))
    if done.returncode == 2 and "Traceback" not in done.stderr:
        return Outcome("error", done.stderr)
    return Outcome("traceback", text[-2000:])


def cli_subprocess(*argv, cwd=None) -> Outcome:
    """``redyn ARGV`` in a fresh interpreter with MEMORY of address space and LIMIT s."""
    cwd = Path(cwd or tempfile.mkdtemp(prefix="fuzz-"))
    code = ("import resource, sys; resource.setrlimit(resource.RLIMIT_AS, "
            f"({MEMORY}, {MEMORY})); from redyn.cli import main; sys.exit(main(sys.argv[1:]))")
    try:
        done = subprocess.run([sys.executable, "-c", code, *argv], cwd=cwd, text=True,
                              capture_output=True, timeout=LIMIT, env=os.environ.copy())
    except subprocess.TimeoutExpired:
        return Outcome("hang", f"over {LIMIT:g} s")
    text = done.stdout + done.stderr
    if done.returncode == 0:
        return Outcome("ok", text)
    if done.returncode == 2 and "Traceback" not in done.stderr:
        return Outcome("error", done.stderr)
    return Outcome("traceback", text[-2000:])


def api(call: Callable[[], object]) -> Outcome:
    """An API call: its RedynError a refusal, its other exceptions tracebacks, its returned
    numbers (arrays, floats, dataclass fields) checked finite."""
    from redyn.errors import RedynError

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            with time_limit(LIMIT):
                value = call()
        except _Hang:
            return Outcome("hang", f"over {LIMIT:g} s")
        except RedynError as exc:
            return Outcome("error", str(exc))
        except Exception as exc:                  # noqa: BLE001  (what the user would see)
            return Outcome("traceback", f"{type(exc).__name__}: {exc}")
    return Outcome("ok", "", values=_numbers(value), noise=_noise(caught))


def _numbers(value, depth=0) -> tuple:
    if depth > 3 or value is None or isinstance(value, (str, bytes, bool)):
        return ()
    if isinstance(value, (int, float, np.number)):
        return (float(value),)
    if isinstance(value, np.ndarray):
        return (value,) if value.dtype.kind in "fc" else ()
    if isinstance(value, dict):
        return sum((_numbers(v, depth + 1) for v in value.values()), ())
    if isinstance(value, (list, tuple)):
        return sum((_numbers(v, depth + 1) for v in value), ())
    if hasattr(value, "__dataclass_fields__"):
        return sum((_numbers(getattr(value, k), depth + 1) for k in value.__dataclass_fields__),
                   ())
    return ()


def classify(case: Case, out: Outcome) -> str:
    """The class of the outcome of ``case`` (see the module docstring)."""
    if out.kind in ("traceback", "hang"):
        return out.kind
    if out.kind == "error":
        if "redyn: internal error" in out.text:
            return "traceback"
        text = out.text.lower()
        if case.names and not any(n.lower() in text for n in case.names):
            return "unclear"
        return "clean"
    if case.expect == "error":
        return "garbage"
    if NUMBER.search(out.text) or not all(_finite(v) for v in out.values):
        return "non-finite"
    if out.noise:
        return "noisy"
    return "success"


def _finite(v) -> bool:
    a = np.asarray(v)
    return bool(np.all(np.isfinite(a))) if a.dtype.kind in "fc" else True


def run_case(case: Case) -> tuple[str, Outcome]:
    out = case.run()
    return classify(case, out), out


def sample(cases: list[Case], per_family: int) -> list[Case]:
    """The CI sample: the first ``per_family`` light cases of each family (all when
    REDYN_FUZZ=long)."""
    if LONG:
        return list(cases)
    seen: dict[str, int] = {}
    out = []
    for c in cases:
        if c.heavy or seen.get(c.family, 0) >= per_family:
            continue
        seen[c.family] = seen.get(c.family, 0) + 1
        out.append(c)
    return out
