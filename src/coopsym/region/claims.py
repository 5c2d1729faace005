"""Regions of the closed loop's signals and the claims a proof step makes over them.

A :class:`Region` is a box over named signals (joint angles, rates, sliding variables, parameter errors, time,
alpha, ...); a :class:`RegionClaim` is one proof step as a CasADi Function of some of those signals:

* ``kind="identity"``: outputs (residual, scale); the step claims residual = 0 everywhere; a state violates it
  when |residual| > tolerance * scale + atol (scale: the size of the terms that cancel, so the tolerance is
  relative; atol a floor for rounding where the terms themselves vanish).
* ``kind="nonpositive"``: output (value,); the step claims value <= 0 everywhere; a state with value > 0
  violates it.

Any controller's Lyapunov specification can state its steps this way; :func:`flatten` turns a claim into one
Function of the region's stacked vector, which the samplers, the optimizer and the certificates read.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..errors import ConfigError

KINDS = ("identity", "nonpositive")


@dataclass(frozen=True)
class Signal:
    """One named signal of a region: its size, bounds (lo, hi) per entry, unit, and whether its entries are angles
    (their sin and cos are then exact in the identity certificates)."""

    name: str
    lo: tuple[float, ...]
    hi: tuple[float, ...]
    unit: str = ""
    angle: bool = False

    def __post_init__(self):
        object.__setattr__(self, "lo", tuple(float(v) for v in np.atleast_1d(self.lo)))
        object.__setattr__(self, "hi", tuple(float(v) for v in np.atleast_1d(self.hi)))

    @property
    def size(self) -> int:
        return len(self.lo)


def envelope(values, widen: float, floor: float, *, include_zero: bool = False) -> tuple[tuple, tuple]:
    """(lo, hi) of a box around samples ``values`` (N, size): their envelope widened about its centre by
    ``widen``, each half width at least ``floor``; ``include_zero`` stretches the envelope to contain 0 first."""
    v = np.asarray(values, float).reshape(np.shape(values)[0], -1)
    lo, hi = np.min(v, axis=0), np.max(v, axis=0)
    if include_zero:
        lo, hi = np.minimum(lo, 0.0), np.maximum(hi, 0.0)
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    half = np.maximum(half * widen, floor)
    return tuple(mid - half), tuple(mid + half)


@dataclass(frozen=True)
class Region:
    """A box over named signals, and how it was made (``origin``: e.g. "the run's envelope widened x 1.5")."""

    signals: tuple[Signal, ...]
    origin: str = ""

    def __post_init__(self):
        object.__setattr__(self, "signals", tuple(self.signals))
        problems = []
        names = [s.name for s in self.signals]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            problems.append(f"signal(s) named twice: {dup}")
        for s in self.signals:
            if len(s.lo) != len(s.hi):
                problems.append(f"{s.name}: {len(s.lo)} lower bounds, {len(s.hi)} upper")
            elif not all(np.isfinite(s.lo)) or not all(np.isfinite(s.hi)):
                problems.append(f"{s.name}: bounds must be finite, got lo {list(s.lo)} hi {list(s.hi)}")
            elif any(a > b for a, b in zip(s.lo, s.hi)):
                problems.append(f"{s.name}: a lower bound above its upper bound (lo {list(s.lo)}, hi {list(s.hi)})")
        if problems:
            raise ConfigError("region: " + "; ".join(problems))

    def signal(self, name: str) -> Signal:
        for s in self.signals:
            if s.name == name:
                return s
        raise ConfigError(f"region: no signal {name!r}; it has {', '.join(s.name for s in self.signals)}")

    @property
    def lo(self) -> np.ndarray:
        return np.concatenate([s.lo for s in self.signals])

    @property
    def hi(self) -> np.ndarray:
        return np.concatenate([s.hi for s in self.signals])

    @property
    def size(self) -> int:
        return int(sum(s.size for s in self.signals))

    def slices(self) -> dict[str, slice]:
        out, k = {}, 0
        for s in self.signals:
            out[s.name] = slice(k, k + s.size)
            k += s.size
        return out

    def named(self, x: np.ndarray) -> dict[str, list[float]]:
        """A stacked state as signal name -> values."""
        x = np.asarray(x, float)
        return {name: [float(v) for v in x[sl]] for name, sl in self.slices().items()}

    def location(self, x: np.ndarray) -> dict[str, list[float]]:
        """Where a state lies in the box: per entry 0 at the lower bound, 1 at the upper."""
        lo, hi = self.lo, self.hi
        frac = np.where(hi > lo, (np.asarray(x, float) - lo) / np.where(hi > lo, hi - lo, 1.0), 0.5)
        return {name: [round(float(v), 4) for v in frac[sl]] for name, sl in self.slices().items()}

    def restricted(self, names) -> "Region":
        keep = set(names)
        return Region(tuple(s for s in self.signals if s.name in keep), self.origin)


@dataclass(frozen=True)
class RegionClaim:
    """One proof step over a region (see the module docstring). ``function``'s inputs are named after region
    signals; ``tolerance`` is relative (identities) or absolute on the value (nonpositive claims, usually 0);
    ``splits``: signals whose entries branch-and-bound cuts at 0 first (sliding variables: a product of two
    factors of one sign is tight). ``exact`` (identities): the same residual with the model's parameters as
    further inputs (any names not in the region), for the exact certificate: a nominal model's constants are
    rounded separately in each expression, so an identity that holds for every parameter value can miss exact
    zero by rounding at the nominal ones; proven with the parameters free, it holds at every value."""

    id: str
    claim: str
    kind: str
    function: ca.Function
    tolerance: float = 0.0
    splits: tuple[str, ...] = ()
    note: str = ""
    expected: str = ""  # what the proof says of the step: "holds everywhere", "holds outside a residual set", ...
    exact: ca.Function | None = None  # the residual with the model's parameters as inputs too (identities)
    atol: float = 0.0  # identities: an absolute floor added to tolerance * scale (rounding where scale -> 0)
    along: str = ""  # the id of the check of the same step along a run (lyap.*), if there is one

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ConfigError(f"claim {self.id}: kind {self.kind!r}; valid: {', '.join(KINDS)}")
        n_out = 2 if self.kind == "identity" else 1
        if self.function.n_out() < n_out or any(self.function.nnz_out(i) != 1 for i in range(n_out)):
            raise ConfigError(f"claim {self.id}: a {self.kind} claim's Function returns {n_out} scalar(s) "
                              f"({'residual, scale' if n_out == 2 else 'value'})")


def flatten(claim: RegionClaim, region: Region) -> tuple[ca.Function, ca.Function]:
    """(value, violation) as Functions of the region's stacked vector x: ``value`` the claim's residual (identity)
    or value, ``violation`` > 0 exactly where the claim fails (|residual| - tol * scale, or value - tol)."""
    x = ca.SX.sym("x", region.size)
    sl = region.slices()
    args = []
    for name in claim.function.name_in():
        if name not in sl:
            raise ConfigError(f"claim {claim.id}: its input {name!r} is not a signal of the region "
                              f"({', '.join(sl)})")
        n = claim.function.nnz_in(name)
        if sl[name].stop - sl[name].start != n:
            raise ConfigError(f"claim {claim.id}: input {name!r} has {n} entries, the region's signal "
                              f"{sl[name].stop - sl[name].start}")
        args.append(x[sl[name]])
    outs = claim.function(*args)
    outs = outs if isinstance(outs, (list, tuple)) else [outs]
    if claim.kind == "identity":
        value, violation = outs[0], ca.fabs(outs[0]) - claim.tolerance * outs[1] - claim.atol
    else:
        value, violation = outs[0], outs[0] - claim.tolerance
    return (ca.Function(f"{_c_name(claim.id)}_value", [x], [value], ["x"], ["value"]),
            ca.Function(f"{_c_name(claim.id)}_violation", [x], [violation], ["x"], ["violation"]))


def _c_name(text: str) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in text)


@dataclass(frozen=True)
class RegionCheck:
    """What the region check found for one claim (the JSON of ``coopsym lyapunov --region``)."""

    id: str
    claim: str
    verdict: str  # "proven" | "no counterexample" | "falsified" | "undecided"
    worst_violation: float
    worst_state: dict | None
    worst_location: dict | None
    samples: int
    starts: int
    seconds: float
    samples_per_second: float
    certificate: dict = field(default_factory=dict)
    expected: str = ""
    note: str = ""
    along: str = ""

    def as_dict(self) -> dict:
        return {"id": self.id, "claim": self.claim, "verdict": self.verdict,
                "worst_violation": self.worst_violation, "worst_state": self.worst_state,
                "worst_location": self.worst_location, "samples": self.samples, "starts": self.starts,
                "seconds": self.seconds, "samples_per_second": self.samples_per_second,
                "certificate": self.certificate, "expected": self.expected, "note": self.note,
                "along": self.along}
