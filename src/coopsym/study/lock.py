"""A study folder has one writer: the study that runs there holds an advisory lock (``fcntl.flock``) on its
``.lock`` file for as long as it runs, with its process id written in it. A second study (or a resume, or
``--fresh``) on the same folder is refused with the holder's pid; ``--report-only`` reads the folder without the
lock and without changing anything the running study owns. The lock goes with the process (a killed study leaves
none behind: the kernel releases it), so a stale ``.lock`` file is harmless."""
from __future__ import annotations

import contextlib
import fcntl
import os
from pathlib import Path
from typing import Iterator

from ..errors import ConfigError

LOCK = ".lock"
_HELD: set[int] = set()  # this process's lock descriptors: a forked pool worker closes its copies


def _close_held_in_child() -> None:
    """After a fork: the child's copies of the lock descriptors closed (the parent alone holds the lock: a
    worker outliving a killed study for a moment must not keep the folder locked)."""
    for fd in list(_HELD):
        with contextlib.suppress(OSError):
            os.close(fd)
    _HELD.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_close_held_in_child)


class StudyInUse(ConfigError):
    """The study folder is held by another running study."""

    def __init__(self, out: Path, pid: str):
        self.pid = pid
        super().__init__(f"study folder {out} is in use by pid {pid or '(unknown)'} (a study running there); wait "
                         f"for it to finish, look at its partial results with --report-only, or choose another --out")


def _holder(fd: int) -> str:
    with contextlib.suppress(OSError, ValueError):
        os.lseek(fd, 0, os.SEEK_SET)
        return os.read(fd, 32).decode("ascii").strip()
    return ""


def _open(out: Path) -> int:
    return os.open(out / LOCK, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC | os.O_NOFOLLOW, 0o644)


@contextlib.contextmanager
def hold(out: Path) -> Iterator[None]:
    """Hold ``out``'s lock for the block, or raise :class:`StudyInUse` naming the process that holds it."""
    fd = _open(out)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise StudyInUse(out, _holder(fd)) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        _HELD.add(fd)
        yield
    finally:
        _HELD.discard(fd)
        os.close(fd)  # releases the lock


def holder(out: Path) -> str | None:
    """The pid (as written) of the study running in ``out``, or None when none holds it."""
    if not (out / LOCK).is_file():
        return None
    fd = _open(out)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return _holder(fd) or "(unknown)"
        return None
    finally:
        os.close(fd)
