"""File output, the one writer every stage uses: a file is written whole or not at all.

* The destination is checked first (:func:`check_file_destination`, :func:`check_directory`): a folder where a
  file goes, a regular file where a folder goes, a parent that cannot be created or written is an
  :class:`~coopsym.errors.OutputError` naming the path and the cause, before any work is done.
* The content goes to a temporary file beside the target, which is then renamed over it (readers see the old
  file or the whole new one, never a part); on any failure the temporary file is removed.
* Files get the permissions of the process's umask (``mkstemp`` alone would leave them 0600).
* OS errors (a full disk, a read-only folder, ...) become one-line OutputErrors naming the path and the cause.
"""
from __future__ import annotations

import contextlib
import errno
import os
import stat
import tempfile
from pathlib import Path
from typing import Callable, Iterator

from .errors import OutputError

FIGURE_SUFFIXES = (".png", ".pdf", ".svg", ".svgz", ".jpg", ".jpeg", ".tif", ".tiff", ".webp", ".eps", ".ps")
"""The figure formats matplotlib writes without extra software."""


def os_error(path, err: OSError, doing: str = "write") -> OutputError:
    """One line: what could not be done to which path, and why (the OS's words)."""
    why = err.strerror or str(err)
    if err.errno == errno.ENOSPC:
        why += " (the disk is full)"
    return OutputError(f"cannot {doing} {path}: {why}")


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _existing_ancestor(path: Path) -> Path:
    """The nearest ancestor of ``path`` (or ``path``) that exists."""
    p = path
    while not os.path.lexists(p) and p != p.parent:
        p = p.parent
    return p


def check_directory(path: str | os.PathLike, what: str = "output folder") -> Path:
    """``path`` is, or can be created as, a writable folder (nothing is created here)."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputError(f"{what} {p}: is a file, expected a folder (give another path, or remove the file)")
    base = _existing_ancestor(p.absolute())
    if not base.is_dir():
        raise OutputError(f"{what} {p}: {base} is a file, so no folder can be made below it")
    if not os.access(base, os.W_OK | os.X_OK):
        raise OutputError(f"{what} {p}: {base} is not writable (permission denied)")
    return p


def check_file_destination(path: str | os.PathLike, what: str = "output file",
                           suffixes: tuple[str, ...] = ()) -> Path:
    """``path`` can be written as a file: not a folder, its folder creatable and writable, its suffix one of
    ``suffixes`` when given."""
    p = Path(path)
    if suffixes and p.suffix.lower() not in suffixes:
        raise OutputError(f"{what} {p}: unsupported extension {p.suffix or '(none)'!r}; expected one of "
                          f"{', '.join(suffixes)}")
    if p.is_dir():
        raise OutputError(f"{what} {p}: is a folder, expected a file name (e.g. {p / ('out' + (suffixes or ('',))[0])})")
    if p.exists() and not stat.S_ISREG(p.stat().st_mode):
        raise OutputError(f"{what} {p}: exists and is not a regular file")
    check_directory(p.parent, f"the folder of {what} {p}")
    return p


def make_directory(path: str | os.PathLike, what: str = "output folder") -> Path:
    """Create the folder ``path`` (and its parents) or raise an OutputError that says why not."""
    p = check_directory(path, what)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise os_error(p, err, "create the folder") from None
    return p


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary path beside ``path`` (same suffix) to write to; renamed over ``path`` when the block ends
    without an error, removed otherwise. OS errors are OutputErrors naming ``path``."""
    path = Path(path)
    check_file_destination(path)
    make_directory(path.parent, f"the folder of {path}")
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
        os.close(fd)
    except OSError as err:
        raise os_error(path, err) from None
    IN_FLIGHT.add(tmp)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except OSError as err:
        raise os_error(path, err) from None
    finally:
        IN_FLIGHT.discard(tmp)
        with contextlib.suppress(OSError):
            if os.path.exists(tmp):
                os.unlink(tmp)


IN_FLIGHT: set[str] = set()
"""The temporary files being written in this process (a worker terminated by its pool removes them on the way
out: :func:`remove_in_flight`). A forked child starts with none: those are its parent's."""
if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=IN_FLIGHT.clear)


def remove_in_flight() -> None:
    """Remove this process's temporary files of writes not finished (from a signal handler)."""
    for tmp in list(IN_FLIGHT):
        with contextlib.suppress(OSError):
            os.unlink(tmp)


def atomic_write(path: str | os.PathLike, write: Callable[[Path], None]) -> Path:
    """``write(tmp)`` writes the content to the temporary path ``tmp``; then it replaces ``path``."""
    with atomic_path(path) as tmp:
        write(tmp)
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (UTF-8, flushed to disk before the rename)."""
    def write(tmp: Path) -> None:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())

    return atomic_write(path, write)


MAX_INPUT_BYTES = 1 << 30
"""The default bound of :func:`read_user_file` (a run file of a long simulation is some hundred MB)."""


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def open_user_file(path: str | os.PathLike, what: str = "input file", *, max_bytes: int = MAX_INPUT_BYTES):
    """A binary file object of the file a user handed in: a regular file only (a FIFO, a device such as
    /dev/zero, a socket or a folder is refused before anything is read: it is opened without blocking and checked
    on that descriptor), at most ``max_bytes``; else a ConfigError naming it."""
    from .errors import ConfigError

    p = Path(path)
    if not str(path):
        raise ConfigError(f"{what}: an empty path; give the file's name")
    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except FileNotFoundError:
        raise ConfigError(f"{what} {str(path)!r} does not exist") from None
    except IsADirectoryError:
        raise ConfigError(f"{what} {path}: is a directory; expected a file") from None
    except OSError as err:
        raise ConfigError(f"{what} {path}: cannot read it: {err.strerror or err}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise ConfigError(f"{what} {path}: is {_kind(st.st_mode)}; expected a regular file")
        if st.st_size > max_bytes:
            raise ConfigError(f"{what} {path}: {st.st_size} bytes, more than the {max_bytes} accepted")
        os.set_blocking(fd, True)
        fh = os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise
    return fh


def read_user_file(path: str | os.PathLike, what: str = "input file", *, max_bytes: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of a file a user handed in (:func:`open_user_file`'s checks; a file that grows past
    ``max_bytes`` while it is read is refused too)."""
    from .errors import ConfigError

    with open_user_file(path, what, max_bytes=max_bytes) as fh:
        data = fh.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise ConfigError(f"{what} {path}: more than the {max_bytes} bytes accepted")
    return data


def append_line(path: str | os.PathLike, line: str) -> None:
    """Append one line to ``path`` (a table that grows a row at a time; a crash loses at most that row)."""
    try:
        with open(path, "a", encoding="utf-8") as fh:
            fh.write(line if line.endswith("\n") else line + "\n")
            fh.flush()
    except OSError as err:
        raise os_error(path, err, "append to") from None
