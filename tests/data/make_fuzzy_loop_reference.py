"""Writes tests/data/fuzzy_loop_a568ddb.npz: the fuzzy controllers' compiled loop as it was at commit a568ddb
(before the in-place parameter kernels), the reference ``tests/test_fuzzy_kernels.py`` compares the exact mode
with bit for bit.

    COOPSYM_CACHE=... .venv/bin/python tests/data/make_fuzzy_loop_reference.py

Runs (RUNS below): 2 s of the AFC and the HIC at alpha 0 and 1, and 0.5 s monitored runs with a seeded random
Theta* (the monitored controllers carry it). Stored per run: the whole log (every sample), the final loop state
without its adapted-parameter blocks, and SHA-256 digests of the full final state and of the log bytes (the
parameter blocks are ~10^5 doubles per arm: the digest checks them bit for bit in a few bytes).
"""
from __future__ import annotations

import hashlib
import sys
from pathlib import Path

import numpy as np

RUNS = {
    "afc_alpha0": dict(controller="afc", alpha=0.0, duration=2.0),
    "afc_alpha1": dict(controller="afc", alpha=1.0, duration=2.0),
    "hic_alpha0": dict(controller="hic", alpha=0.0, duration=2.0),
    "hic_alpha1": dict(controller="hic", alpha=1.0, duration=2.0),
    "afc_monitor": dict(controller="afc", alpha=1.0, duration=0.5, monitor=True),
    "hic_monitor": dict(controller="hic", alpha=1.0, duration=0.5, monitor=True),
}


def monitored_states(loop, seed: int = 12):
    """Theta(0) = 0 and a seeded random Theta* (N(0, 0.1^2)) in the blocks after the controller's own state."""
    rng = np.random.default_rng(seed)
    out = []
    for s in loop.controller.initial_states:
        s = s.copy()
        half = _star_size(loop.controller.name, s.size)
        s[s.size - half:] = rng.normal(0.0, 0.1, half)
        out.append(s)
    return out


def _star_size(name: str, size: int) -> int:
    # AFC: state = [Theta (3 L n); qd_prev (n); Theta* (3 L n)]; HIC: [phi (p); Theta (T); held (2n); Theta* (T)]
    n, L = 3, 15625
    if name.startswith("afc"):
        return 3 * L * n
    return 3 * 125 * 3 + L * 3


def run(spec: dict, **options):
    """One run of ``spec`` (``options``: more flat options, e.g. fuzzy_kernel='exact', or gains=...). Written for
    the a568ddb API (``SimulationConfig(**spec)``); ported to ``coopsym.runs`` since, with the same runs."""
    from coopsym import runs as ex

    spec = dict(spec, **options)
    cfg = ex.make_config(spec.pop("controller"), **spec)
    setup = ex.setup_run(cfg)
    states = monitored_states(setup.loop) if cfg.monitor else None
    Zf, logs = setup.loop.run(ex.initial_state(setup), setup.parameter_vector(), states=states)
    return setup.loop, Zf, logs


def small_mask(loop) -> np.ndarray:
    """True on the loop-state entries that are not adapted-parameter (or Theta*) blocks."""
    mask = np.ones(loop.layout.n_z, bool)
    off = loop.layout.n_x
    for s in loop.controller.initial_states:
        n, L, L1 = 3, 15625, 125
        name = loop.controller.name
        if name.startswith("afc"):
            mask[off : off + 3 * L * n] = False
            if s.size > 3 * L * n + n:
                mask[off + 3 * L * n + n : off + s.size] = False
        else:
            T = 3 * L1 * n + L * n
            mask[off + 1 : off + 1 + T] = False
            if s.size > 1 + T + n:
                mask[off + 1 + T + 2 * n : off + s.size] = False
        off += s.size
    return mask


def digest(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a, dtype=np.float64).tobytes()).hexdigest()


def main() -> int:
    out = {}
    for name, spec in RUNS.items():
        loop, Zf, logs = run(spec)
        out[f"{name}_logs"] = logs
        out[f"{name}_final_small"] = Zf[small_mask(loop)]
        out[f"{name}_final_sha256"] = np.array(digest(Zf))
        out[f"{name}_logs_sha256"] = np.array(digest(logs))
        print(name, logs.shape, Zf.shape, file=sys.stderr)
    path = Path(__file__).with_name("fuzzy_loop_a568ddb.npz")
    np.savez_compressed(path, **out)
    print(path, path.stat().st_size, file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
