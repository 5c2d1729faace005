"""The compile cache's guards: a library is loaded only when it is the file that was built (size and SHA-256
recorded beside it when it was built), and a cache folder that cannot be written is replaced, with a warning,
by a temporary folder for the process (:mod:`coopsym.codegen` builds the libraries)."""
from __future__ import annotations

import hashlib
import tempfile
import warnings
from pathlib import Path


def fingerprint(path: Path) -> str:
    """'size sha256' of a file."""
    data = path.read_bytes()
    return f"{len(data)} {hashlib.sha256(data).hexdigest()}"


def intact(library: Path, stamp: Path) -> bool:
    """Whether ``library`` is the file that was built (size and SHA-256 as its stamp says): loading a truncated
    shared library crashes the process (SIGBUS), so it is checked before every load."""
    try:
        expected = stamp.read_text().strip()
        size = library.stat().st_size
    except OSError:
        return False
    return expected.split(" ")[0] == str(size) and fingerprint(library) == expected


class CacheFallbackWarning(UserWarning):
    """The compile cache cannot be written; this process compiles into a temporary folder instead."""


_FALLBACK: dict[str, Path] = {}


def usable_cache(root: Path) -> Path:
    """``root``, created if needed, when it is a writable folder; else (with a CacheFallbackWarning, once per
    process) a temporary folder that serves this process."""
    try:
        root.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=root, prefix=".probe-")
        probe.close()
        return root
    except OSError as err:
        why = err.strerror or str(err)
    if str(root) not in _FALLBACK:
        _FALLBACK[str(root)] = Path(tempfile.mkdtemp(prefix="coopsym-cache-"))
        warnings.warn(f"compile cache {root}: {why}; compiling into {_FALLBACK[str(root)]} for this process "
                      f"(set COOPSYM_CACHE to a writable folder to keep the libraries)", CacheFallbackWarning,
                      stacklevel=3)
    return _FALLBACK[str(root)]
