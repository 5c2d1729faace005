"""Limits on a run's work, decided before the work: the log a run would keep (samples x logged values x 8 bytes)
and the RK4 substeps per sample. The log limit is ``$COOPSYM_MAX_LOG_GB`` (GiB, default 4), which
``--max-log-gb`` sets for a command and the processes it starts."""
from __future__ import annotations

import math
import os

from ..errors import ConfigError

DEFAULT_MAX_LOG_GB = 4.0
MAX_SUBSTEPS = 1000
"""The most RK4 steps per sample (a stiffer plant wants a smaller dt, not 10^6 substeps)."""


def max_log_bytes() -> float:
    """The log limit in bytes (``$COOPSYM_MAX_LOG_GB``; a value that is not a positive number is refused)."""
    text = os.environ.get("COOPSYM_MAX_LOG_GB", "")
    if not text:
        return DEFAULT_MAX_LOG_GB * 2**30
    try:
        gb = float(text)
    except ValueError:
        gb = math.nan
    if not (math.isfinite(gb) and gb > 0):
        raise ConfigError(f"COOPSYM_MAX_LOG_GB: expected a positive number of GiB, got {text!r}")
    return gb * 2**30


def check_log_size(n_steps: int, n_log: int, duration: float, dt: float) -> None:
    """Refuse a run whose log (``n_steps`` samples of ``n_log`` doubles) would pass the limit, naming the estimate."""
    size, limit = float(n_steps) * n_log * 8, max_log_bytes()
    if size > limit:
        raise ConfigError(f"the run would log {n_steps:.4g} samples x {n_log} values = {size / 2**30:.4g} GiB "
                          f"(duration {duration:g} s / dt {dt:g} s), above the limit of {limit / 2**30:.4g} GiB: "
                          f"shorten --duration, raise --dt, or raise the limit with --max-log-gb")
