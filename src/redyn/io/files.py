"""Files in and out: bounded reads of regular files, atomic writes, safe output names.

Every file redyn reads goes through ``read_text`` / ``read_bytes``: a regular file (no
device, FIFO or folder), at most ``MAX_FILE_BYTES``, else an error of the caller's class
naming the path. Every file redyn writes goes through ``atomic_write``: the text goes to a
temporary file beside the target and is renamed into place only when complete, so a failed
run leaves no half file, and without ``overwrite`` an existing file is never replaced
(even one that appears while the output is being made). ``output_name`` turns a name that
comes from a model file into a file name that stays inside its folder.
"""

from __future__ import annotations

import contextlib
import os
import re
import stat
import tempfile
from pathlib import Path

from redyn.errors import (
    ModelFileError,
    OutputError,
    OutputExistsError,
    RedynError,
    refuse_existing,
)

_UMASK = os.umask(0o022)
os.umask(_UMASK)
#: The permissions of every file redyn writes: those of open(path, "w"), 0666 less the umask
#: (a temporary file alone would be private, 0600).
FILE_MODE = 0o666 & ~_UMASK

MAX_FILE_BYTES = 256 * 1024**2     # 256 MiB: a 1 kHz rig for hours, far beyond any model file


def _fail(error: type[RedynError], path, message: str) -> RedynError:
    """``error`` located at ``path``: a ModelFileError keeps it as its ``path``."""
    if issubclass(error, ModelFileError):
        return error(message, str(path))
    return error(f"{path}: {message}")


def _checked(path, error: type[RedynError], what: str, limit: int) -> Path:
    path = Path(path)
    try:
        st = path.stat()
    except FileNotFoundError:
        raise _fail(error, path, f"{what} not found") from None
    except OSError as exc:
        raise _fail(error, path, f"cannot read the {what} ({exc.strerror or exc})") from None
    if not stat.S_ISREG(st.st_mode):
        kind = "a folder" if stat.S_ISDIR(st.st_mode) else "not a regular file (a device, a pipe)"
        raise _fail(error, path, f"cannot read the {what}: it is {kind}")
    if st.st_size > limit:
        raise _fail(error, path, f"{st.st_size / 1024**2:.1f} MiB is larger than the "
                    f"{limit / 1024**2:.0f} MiB a {what} may have")
    return path


def read_bytes(path, error: type[RedynError], what: str = "file",
               limit: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of the regular file ``path`` (at most ``limit``), or ``error`` naming it."""
    path = _checked(path, error, what, limit)
    try:
        with open(path, "rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise _fail(error, path, f"cannot read the {what} ({exc.strerror or exc})") from None
    if len(data) > limit:
        raise _fail(error, path, f"larger than the {limit / 1024**2:.0f} MiB a {what} may have")
    return data


def read_text(path, error: type[RedynError], what: str = "file",
              limit: int = MAX_FILE_BYTES, encoding: str = "utf-8-sig") -> str:
    """The text of the regular file ``path`` (UTF-8, a BOM allowed), or ``error``."""
    data = read_bytes(path, error, what, limit)
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as exc:
        raise _fail(error, path, f"not a UTF-8 text file ({exc.reason} at byte "
                    f"{exc.start})") from None


def output_folder(folder) -> Path:
    """``folder``, created if missing; an OutputError (before any long work) when it is a
    file or cannot be made."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise OutputError(f"{folder}: exists and is not a folder") from None
    except OSError as exc:
        raise OutputError(f"{folder}: cannot make the output folder "
                          f"({exc.strerror or exc})") from None
    if not folder.is_dir():
        raise OutputError(f"{folder}: exists and is not a folder")
    return folder


@contextlib.contextmanager
def atomic_write(path, overwrite: bool = False, mode: str = "w", encoding: str | None = "utf-8",
                 newline: str | None = None):
    """Write ``path`` atomically: yields a file object on a temporary file beside it,
    renamed into place when the block ends without error (removed otherwise). Without
    ``overwrite`` an existing ``path`` raises OutputExistsError, before and after."""
    path = Path(path)
    refuse_existing([path], overwrite)
    folder = output_folder(path.parent)
    binary = "b" in mode
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise OutputError(f"{path}: cannot write ({exc.strerror or exc})") from None
    try:
        text = {} if binary else {"encoding": encoding, "newline": newline}
        os.fchmod(fd, FILE_MODE)
        with os.fdopen(fd, mode, **text) as fh:
            yield fh
        if overwrite:
            os.replace(tmp, path)
        else:
            try:
                os.link(tmp, path)          # fails if it appeared meanwhile: never replaced
            except FileExistsError:
                raise OutputExistsError([path]) from None
            os.unlink(tmp)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_text(path, text: str, overwrite: bool = False) -> Path:
    """``text`` into ``path`` atomically (UTF-8); returns the path."""
    with atomic_write(path, overwrite) as fh:
        fh.write(text)
    return Path(path)


def save_figure(fig, path, overwrite: bool = False, **savefig) -> Path:
    """A Matplotlib figure into ``path`` (format from its suffix), atomically."""
    path = Path(path)
    with atomic_write(path, overwrite, mode="wb") as fh:
        fig.savefig(fh, format=path.suffix.lstrip(".") or "png", **savefig)
    return path


_UNSAFE = re.compile(r"[^A-Za-z0-9_.+-]+")


def output_name(name: str, fallback: str = "model") -> str:
    """A file-name stem from ``name`` (a model's name, say) that cannot leave its folder:
    letters, digits and ``_.+-`` only, no leading dot, at most 100 characters."""
    stem = _UNSAFE.sub("_", str(name)).lstrip(".")[:100].strip("_")
    return stem or fallback
