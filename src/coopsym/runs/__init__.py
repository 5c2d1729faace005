"""A run, set up once: a :class:`~coopsym.runs.config.SimulationConfig` (what to run) becomes a frozen
:class:`~coopsym.runs.setup.RunSetup` (the cooperative model, trajectory, scenario, disturbance, plant,
controller and compiled loop, built by :func:`~coopsym.runs.setup.setup_run` and memoized), which
:func:`~coopsym.runs.simulate.simulate` turns into a :class:`~coopsym.sim.results.SimResult`.

* :mod:`~coopsym.runs.config`: the configuration and the thesis's open choices of gains (numbers only).
* :mod:`~coopsym.runs.setup`: configuration -> RunSetup; the only place a system file is read for a run.
* :mod:`~coopsym.runs.simulate`: the initial state, one run, and packaging the loop's log into named signals.
* :mod:`~coopsym.runs.runner`: many runs: the on-disk result cache, the process pool (workers, and their
  compiled loops, kept alive across runs) and retries, for ``reproduce``, ``sweep`` and ``study`` alike.
"""
from __future__ import annotations

from .config import (CONTROLLERS, DEFAULT_GAINS,
                     FLGains, NoController, PlantOptions, RunOptions, SimulationConfig, make_config, with_gains,
                     with_options)
from .runner import config_key, run_cached, run_many
from .setup import (THESIS_TRAJECTORY, RunSetup, compiled_loop, compliance_for, disturbance_for, disturbance_of,
                    setup_of_loop, setup_run, thesis_compliance, with_scenario)
from .simulate import grasped_state, ik_for_grasps, initial_state, package, simulate, simulate_partial

__all__ = ["CONTROLLERS", "DEFAULT_GAINS",
           "THESIS_TRAJECTORY", "FLGains", "NoController", "PlantOptions", "RunOptions", "RunSetup", "SimulationConfig",
           "make_config", "with_options", "compiled_loop", "compliance_for", "disturbance_of", "config_key", "disturbance_for", "grasped_state",
           "ik_for_grasps", "initial_state", "package", "run_cached", "run_many", "setup_of_loop", "setup_run", "simulate",
           "simulate_partial", "thesis_compliance", "with_gains", "with_scenario"]
