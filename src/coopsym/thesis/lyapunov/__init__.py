"""The Lyapunov functions of the thesis's theorems, one specification each, in the protocol of
:mod:`coopsym.lyapunov.spec` (``theorem``, ``analyse(config, ...)``, ``check_run(setup, result)`` when one plain
run is enough): the CAC's (the analogue of Thm 4.3.1: phi* is the true payload mass), the AFC's (Thm 6.4.1,
(6.17)) and the HIC's (Thm 7.4.1, (7.32)-(7.34)); both fuzzy ones fit Theta* on a plain run
(:mod:`.fit`) and read V on a second, monitored one. Their terms are :mod:`.terms`, the signals they are made of
:mod:`.signals`; the checks are the generic core's (:mod:`coopsym.lyapunov.checks`).

The functions, the split of their derivatives and the choices behind the fit are stated in
:mod:`coopsym.lyapunov`'s docstring.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ...errors import ConfigError
from ...lyapunov.analysis import LyapunovAnalysis
from ...lyapunov.checks import lyapunov_checks
from ...runs.setup import setup_run
from ...runs.simulate import simulate_partial
from ..controllers import hic_structure
from .fit import FuzzyFit, fit_prediction, fit_theta_star, monitored_states  # noqa: F401
from .signals import ArmSignals, arm_signals  # noqa: F401
from .terms import CONTROLLER_TERMS, THEOREMS, cac_lyapunov_terms, fuzzy_lyapunov_terms  # noqa: F401


def cac_lyapunov_checks(setup, res, **tolerances):
    """Every Lyapunov check on the CAC run ``res`` made with ``setup``, the skew check included."""
    return lyapunov_checks(cac_lyapunov_terms(setup, res), setup, res, **tolerances)


@dataclass(frozen=True)
class CACLyapunov:
    """The CAC's V_i = 1/2 s^T D s + 1/2 x~^T K_i x~ + 1/2 phi~^T Gamma phi~ along one plain run."""

    theorem: str = THEOREMS["cac"]
    per_run: bool = True
    fits: bool = False
    note: str | None = None

    def check_run(self, setup, result, **tolerances):
        return cac_lyapunov_checks(setup, result, **tolerances)

    def region_plan(self, analysis, *, widen: float = 1.5):
        """Theorem 4.3.1's steps over the run's envelope (:mod:`coopsym.thesis.proof_regions`)."""
        from ..proof_regions import region_plan

        return region_plan(analysis, widen=widen)

    def analyse(self, config, *, n_fit: int | None = None, plain=None, **tolerances) -> LyapunovAnalysis:
        setup = setup_run(config)
        res = simulate_partial(setup)
        terms = cac_lyapunov_terms(setup, res)
        return LyapunovAnalysis(setup, res, terms, lyapunov_checks(terms, setup, res, **tolerances))


@dataclass(frozen=True)
class FuzzyLyapunov:
    """The AFC's or HIC's V: Theta* fitted along a plain run, V read along a monitored run that carries it."""

    theorem: str
    per_run: bool = False
    fits: bool = True
    needs: str = "a Theta* fit and a second, monitored run"
    rule_grid: bool = False  # the controller's fuzzy structure follows the system (the HIC's): full grid only
    note: str = "a run to fit Theta*, then a monitored run that carries it"

    def region_plan(self, analysis, *, widen: float = 1.5):
        """Theorem 6.4.1's or 7.4.1's steps over the run's envelope (:mod:`coopsym.thesis.proof_regions`)."""
        from ..proof_regions import region_plan

        return region_plan(analysis, widen=widen)

    def analyse(self, config, *, n_fit: int | None = None, plain=None, **tolerances) -> LyapunovAnalysis:
        """Simulate ``config`` and check its Lyapunov function: the plain run (``plain``, or simulated here) gives
        Theta*, then the monitored run gives V and its terms; the largest state difference between the two runs
        is reported (``info["monitor_trajectory_diff"]``)."""
        n_fit = 1500 if n_fit is None else n_fit
        setup = setup_run(config)
        if self.rule_grid and hic_structure(setup.scenario, setup.model) != "full":
            structure = hic_structure(setup.scenario, setup.model)
            raise ConfigError(f"Lyapunov analysis: this system's HIC uses {structure!r} fuzzy systems; the analysis "
                              f"(Theta* fit and monitor) is built for the thesis's full rule grid (arms of up to 3 "
                              f"joints). Analyse its CAC instead (--controller cac)")
        plain_setup = setup_run(dataclasses.replace(config, monitor=False))
        plain = plain if plain is not None else simulate_partial(plain_setup)
        fit = fit_theta_star(plain_setup, plain, n_fit=n_fit)
        monitored = setup_run(dataclasses.replace(config, monitor=True))
        res = simulate_partial(monitored, controller_states=monitored_states(monitored.controller, fit))
        terms = fuzzy_lyapunov_terms(monitored, res, fit)
        n = min(res.time.size, plain.time.size)
        diff = max(float(np.max(np.abs(np.asarray(res.arm(i + 1).q)[:n] - np.asarray(plain.arm(i + 1).q)[:n])))
                   for i in range(terms.m))
        terms.info["monitor_trajectory_diff"] = diff
        return LyapunovAnalysis(monitored, res, terms, lyapunov_checks(terms, monitored, res, **tolerances), fit,
                                plain)


CAC_LYAPUNOV = CACLyapunov()
AFC_LYAPUNOV = FuzzyLyapunov(THEOREMS["afc"])
HIC_LYAPUNOV = FuzzyLyapunov(THEOREMS["hic"], rule_grid=True)
