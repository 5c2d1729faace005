"""A run's proof steps checked over a region (``coopsym lyapunov --region``), for any controller whose Lyapunov
specification states its steps over a region: the region the run suggests, every step as a region claim, the
counterexample search and certificates of :mod:`coopsym.region`, and, where the specification gives one, the
residual set where V-dot <= 0 holds only outside one.

A specification takes part through one method, ``region_plan(analysis, *, widen) -> RegionPlan``:

* a :class:`~coopsym.lyapunov.spec.LyapunovSpec` (V and terms as CasADi expressions) has it built in: each of its
  claims becomes a region claim over the arms' free signals (:mod:`coopsym.lyapunov.spec_region`);
* the thesis's CAC, AFC and HIC state their theorems' steps (:mod:`coopsym.thesis.proof_regions`).

This stage owns :class:`RegionPlan`, :class:`RegionAnalysis` and :func:`region_analysis`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from ..errors import ConfigError
from ..region import Region, RegionCheck, RegionClaim, check_claim
from .analysis import LyapunovAnalysis


@dataclass(frozen=True)
class RegionPlan:
    """What a Lyapunov specification claims over a region: the ``region`` (a box over named signals), its
    ``claims``, and optionally ``residual(checks, *, samples, starts, seed) -> dict | None``: the residual set
    (the ultimate bound of a UUB argument) once the checks are known, None where V-dot <= 0 was not falsified."""

    region: Region
    claims: tuple[RegionClaim, ...]
    residual: Callable | None = None


@dataclass(frozen=True)
class RegionAnalysis:
    """The region, each claim's :class:`~coopsym.region.RegionCheck`, and the residual set (None where V-dot <= 0
    was not falsified or the specification states none)."""

    region: Region
    checks: tuple[RegionCheck, ...]
    residual: dict | None
    widen: float
    certify: bool

    @property
    def unexpected(self) -> tuple[RegionCheck, ...]:
        """Steps the proof says hold everywhere (or on the closed chain) that were falsified."""
        return tuple(c for c in self.checks if c.verdict == "falsified" and c.expected.startswith("holds ")
                     and "residual set" not in c.expected)

    def as_dict(self) -> dict:
        return {"region": {"origin": self.region.origin, "widen": self.widen,
                           "signals": {s.name: {"lo": list(s.lo), "hi": list(s.hi), "unit": s.unit,
                                                "angle": s.angle} for s in self.region.signals}},
                "region_checks": [c.as_dict() for c in self.checks], "residual_set": self.residual,
                "certify": self.certify}

    def table(self) -> str:
        rows = [f"{'claim':44s} {'verdict':18s} {'worst violation':>15s} {'samples':>8s} {'s':>6s}  expected"]
        for c in self.checks:
            rows.append(f"{c.id:44s} {c.verdict:18s} {c.worst_violation:15.3g} {c.samples:8d} {c.seconds:6.1f}  "
                        f"{c.expected}")
        if self.residual is not None:
            r = self.residual
            rows.append(f"residual set: V_s <= {r['level']:.4g} J (||x~|| <= {r['x_err_bound']:.4g}); the run settles "
                        f"to V_s <= {r.get('run_settled_V_s', float('nan')):.4g} J, ||x~|| <= "
                        f"{r.get('run_settled_x_err', float('nan')):.4g} over t in {r.get('run_window')}")
        return "\n".join(rows)


def region_plan(analysis: LyapunovAnalysis, *, widen: float = 1.5) -> RegionPlan:
    """The :class:`RegionPlan` of ``analysis``'s controller's Lyapunov specification."""
    config = analysis.setup.config
    spec = config.spec
    lyap = spec.lyapunov_spec if spec is not None else None
    plan = getattr(lyap, "region_plan", None)
    if plan is None:
        raise ConfigError(f"region checks: the Lyapunov specification of controller {config.controller!r} states no "
                          f"steps over a region (it has no region_plan); a coopsym.LyapunovSpec has one built in")
    return plan(analysis, widen=widen)


def region_analysis(analysis: LyapunovAnalysis, *, widen: float = 1.5, certify: bool = False,
                    samples: int = 100_000, starts: int = 8, seed: int = 0) -> RegionAnalysis:
    """Every proof step of ``analysis``'s controller over the run's envelope widened by ``widen``."""
    if not widen > 0:
        raise ConfigError(f"region checks: widen must be a factor > 0, got {widen}")
    plan = region_plan(analysis, widen=widen)
    checks = tuple(check_claim(claim, plan.region.restricted(claim.function.name_in()), samples=samples,
                               starts=starts, certify=certify, seed=seed) for claim in plan.claims)
    residual = None
    if plan.residual is not None:
        residual = plan.residual(checks, samples=samples, starts=starts, seed=seed)
    return RegionAnalysis(plan.region, checks, residual, widen, certify)
