"""Proof steps checked over a region of the state space, not along one run.

A run samples one curve through the states a Lyapunov argument speaks of; a proof step is a claim over all of
them. This stage takes a :class:`Region` (a box over named closed-loop signals) and :class:`RegionClaim` s (one
proof step each, a CasADi Function of those signals) and, per claim, searches for a counterexample (Sobol and
random sampling on the compiled batched Function, then multi-start ipopt), and where asked certifies it
(identities exactly in a prime field, sign conditions by interval branch-and-bound). :func:`residual_level`
estimates the ultimate bound of a UUB argument where V-dot <= 0 fails near the origin.

* :mod:`~coopsym.region.claims`: Region, Signal, RegionClaim, RegionCheck.
* :mod:`~coopsym.region.check`: the search, the certificates, the residual set.
* :mod:`~coopsym.region.program`, :mod:`~coopsym.region.intervals`, :mod:`~coopsym.region.identity`: a Function's
  program and its evaluation in intervals and in a prime field.
"""
from .check import check_claim, check_claims, residual_level, sample_points
from .claims import Region, RegionCheck, RegionClaim, Signal, envelope, flatten
from .identity import identity_test
from .intervals import prove_nonpositive
from .program import program

__all__ = ["Region", "RegionCheck", "RegionClaim", "Signal", "check_claim", "check_claims", "envelope", "flatten",
           "identity_test", "program", "prove_nonpositive", "residual_level", "sample_points"]
