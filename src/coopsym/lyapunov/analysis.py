"""A run's Lyapunov analysis, end to end: simulate the configuration's setup, fit Theta* (AFC, HIC) on the plain
run, run again with the monitor carrying it, take the terms and run every check.

This stage owns :class:`LyapunovAnalysis` and :func:`analyse`, the one entry point the CLI and the report use.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..checks import CheckReport
from ..errors import ConfigError
from ..runs.config import SimulationConfig
from ..runs.setup import RunSetup, hic_structure, setup_run
from ..runs.simulate import simulate_partial
from ..sim.results import SimResult
from .checks import lyapunov_checks
from .fit import FuzzyFit, fit_theta_star, monitored_states
from .terms import LyapunovTerms, cac_lyapunov_terms, fuzzy_lyapunov_terms


@dataclass(frozen=True)
class LyapunovAnalysis:
    """A run's Lyapunov analysis: the setup of the (monitored) run, the run, its terms and checks, the fit
    (AFC/HIC) and the plain run."""

    setup: RunSetup
    result: SimResult
    terms: LyapunovTerms
    report: CheckReport
    fit: FuzzyFit | None = None
    plain: SimResult | None = None


def analyse(config: SimulationConfig, *, n_fit: int = 1500, plain: SimResult | None = None,
            **tolerances) -> LyapunovAnalysis:
    """Simulate ``config`` and check its Lyapunov function. For the AFC and HIC: the plain run (``plain``, or
    simulated here) gives Theta*, then the monitored run gives V and its terms; the largest state difference
    between the two runs is reported (``info["monitor_trajectory_diff"]``)."""
    setup = setup_run(config)
    if config.controller == "cac":
        res = simulate_partial(setup)
        terms = cac_lyapunov_terms(setup, res)
        return LyapunovAnalysis(setup, res, terms, lyapunov_checks(terms, setup, res, **tolerances))
    if config.controller not in ("afc", "hic"):
        raise ConfigError(f"Lyapunov analysis: controller {config.controller!r} has no Lyapunov function here; "
                          f"valid: cac, afc, hic")
    if config.controller == "hic":
        structure = hic_structure(setup.scenario, setup.model)
        if structure != "full":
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
    diff = max(float(np.max(np.abs(np.asarray(res[f"q{i + 1}"])[:n] - np.asarray(plain[f"q{i + 1}"])[:n])))
               for i in range(terms.m))
    terms.info["monitor_trajectory_diff"] = diff
    return LyapunovAnalysis(monitored, res, terms, lyapunov_checks(terms, monitored, res, **tolerances), fit, plain)
