"""What a run is: a :class:`SimulationConfig` names everything a run depends on (numbers and names only; nothing
here reads a file or builds a model: :func:`coopsym.runs.setup.setup_run` does, once).

Choices the thesis leaves open (THESIS.md §6), made here and reported with every result:

* CAC gains (none are given): gamma = 2 1/s (the sliding surface's time constant 0.5 s, fast against the
  trajectory's 6.6 s), K_s = diag(20, 20, 5) N m s/rad, K_i = diag(100, 100, 10) (N/m, N/m, N m/rad),
  Gamma = 1e-4 (adaptation rate 1e4 kg per unit of Y^T s; the estimate of the 11.2 kg payload reaches about
  60 % in 30 s — the trajectory is a decaying exponential, not persistently exciting, so parameter convergence
  is not expected, only tracking); f_d squeeze 10 N.
* Sampling and integration: the controller at 1 kHz with zero-order hold; the plant by fixed-step RK4 with one
  substep per sample (checked against smaller steps in the tests); adaptation by explicit Euler at 1 kHz.
* The rigid grasp is the default plant (Assumption 3.1.1), Baumgarte rate 50 rad/s; the compliant grasp uses
  k_c = 300 N/m (Table 3.1) on (x, y), k_r = k_c (d/2)^2 = 4.32 N m/rad on psi (the rotational stiffness that
  the two translational springs at the bar's ends would give), and damping ratio 1 on each against half the
  payload (b_c = 2 sqrt(k_c m / 2), b_r = 2 sqrt(k_r I_c / 2)).
* Coulomb friction: sign(qd), as printed (no smoothing).
* Which end each arm holds, and the direction of f_d: see :mod:`coopsym.models.thesis` and
  :mod:`coopsym.control.cac`.
* tau_d^ = 0 in the CAC.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import asdict, dataclass

from ..control.afc import AFCGains
from ..control.cac import CACGains
from ..control.hic import HICGains
from ..errors import ConfigError
from ..models import thesis as th
from ..symbolic.closed_chain import PLANT_PARAMETERS

CONTROLLERS = ("fl", "cac", "afc", "hic", "none")
PLANTS = ("rigid", "compliant")
STARTS = ("thesis", "moving")

THESIS_CAC_GAINS = CACGains(gamma=2.0, K_s=(20.0, 20.0, 5.0), K_i=(100.0, 100.0, 10.0), Gamma=(1e-4,), squeeze=10.0)
# The AFC and HIC share the CAC's sliding-surface and coupling gains, so the comparison isolates what models the
# dynamics; their learning rates 1/Gamma^k = 50 (torque [N m] per unit of basis x s [rad/s] per second).
THESIS_AFC_GAINS = AFCGains(gamma=2.0, K_s=(20.0, 20.0, 5.0), K_i=(100.0, 100.0, 10.0), rates=(50.0, 50.0, 50.0),
                            squeeze=10.0)
THESIS_HIC_GAINS = HICGains(cac=THESIS_CAC_GAINS, rates=(50.0, 50.0), afc_every=4, model_scale=0.5)

@dataclass(frozen=True)
class SimulationConfig:
    """Everything a thesis-system run depends on (its JSON form is saved with every result)."""

    controller: str = "cac"
    alpha: float = 0.0
    duration: float = 30.0
    dt: float = 1e-3
    substeps: int = 1
    plant: str = "rigid"
    friction: bool = True
    start: str = "thesis"
    gains: CACGains = THESIS_CAC_GAINS
    afc: AFCGains = THESIS_AFC_GAINS
    hic: HICGains = THESIS_HIC_GAINS
    fl_omega: float = 3.6
    fl_model_scale: float = 1.0
    arm_gamma: tuple[float, ...] | None = None
    model: str | None = None
    adapt: bool = True
    k_c: float = th.PAYLOAD["k_c"]
    baumgarte: float = 50.0
    backend: str = "c"
    monitor: bool = False  # AFC/HIC: carry Theta* and log the parameter-error signals (coopsym.lyapunov)
    # The plant's run-time parameters besides alpha (PLANT_PARAMETERS): they change "reality" only, the controller
    # keeps its nominal model; None for the disturbance frequency means the model's (10 rad/s for the thesis).
    payload_mass_scale: float = 1.0
    link_inertia_scale: float = 1.0
    friction_scale: float = 1.0
    disturbance_omega: float | None = None

    def problems(self) -> list[str]:
        out = []
        if self.controller not in CONTROLLERS:
            out.append(f"controller: unknown {self.controller!r}; valid: {', '.join(CONTROLLERS)}")
        if self.plant not in PLANTS:
            out.append(f"plant: unknown {self.plant!r}; valid: {', '.join(PLANTS)}")
        if self.start not in STARTS:
            out.append(f"start: unknown {self.start!r}; valid: {', '.join(STARTS)}")
        if not (math.isfinite(self.duration) and self.duration > 0):
            out.append(f"duration: must be > 0 s, got {self.duration}")
        if not (math.isfinite(self.dt) and 0 < self.dt <= self.duration):
            out.append(f"dt: must be in (0, duration], got {self.dt}")
        if self.substeps < 1:
            out.append(f"substeps: must be >= 1, got {self.substeps}")
        if not (math.isfinite(self.k_c) and self.k_c > 0):
            out.append(f"k_c: must be > 0 N/m, got {self.k_c}")
        if self.backend not in ("c", "vm"):
            out.append(f"backend: 'c' or 'vm', got {self.backend!r}")
        out += [msg for p in self.runtime_parameters() if (msg := p.problem(getattr(self, p.name))) is not None]
        return out

    @staticmethod
    def runtime_parameters():
        """The declarations (:data:`~coopsym.symbolic.closed_chain.PLANT_PARAMETERS`) of the run-time plant
        parameters this configuration holds, one field each."""
        return PLANT_PARAMETERS

    def plant_parameters(self) -> dict[str, float]:
        """The run-time plant parameters this configuration sets (one whose default is the model's, only when
        given)."""
        return {p.name: float(getattr(self, p.name)) for p in PLANT_PARAMETERS if getattr(self, p.name) is not None}

    @property
    def n_steps(self) -> int:
        return int(round(self.duration / self.dt))

    def to_dict(self) -> dict:
        return asdict(self)


GAIN_FIELDS = {"cac": "gains", "afc": "afc", "hic": "hic"}


def with_gains(config: SimulationConfig, assignments: dict[str, str]) -> SimulationConfig:
    """``config`` with the chosen controller's gains changed, e.g. {"K_s": "30,30,5", "gamma": "3"}; for the
    HIC, ``cac.<name>`` reaches its CAC part. Unknown names are one error that lists the valid ones."""
    field_name = GAIN_FIELDS.get(config.controller)
    if field_name is None:
        raise ConfigError(f"controller {config.controller!r} has no adjustable gains here; gains exist for "
                          f"{', '.join(GAIN_FIELDS)}")
    gains = getattr(config, field_name)

    def parse(value: str, current):
        if isinstance(current, tuple):
            return tuple(float(v) for v in value.split(","))
        if isinstance(current, int) and not isinstance(current, bool):
            return int(value)
        return None if value.lower() == "none" else float(value)

    problems, updates, nested = [], {}, {}
    valid = [f.name for f in dataclasses.fields(gains)]
    for name, value in assignments.items():
        target, key = (nested, name[4:]) if name.startswith("cac.") and config.controller == "hic" else (updates, name)
        pool = [f.name for f in dataclasses.fields(gains.cac)] if target is nested else valid
        if key not in pool:
            problems.append(f"unknown gain {name!r} for {config.controller}; valid: {', '.join(pool)}"
                            + (" (and cac.<name> for the CAC part)" if config.controller == "hic" else ""))
            continue
        current = getattr(gains.cac if target is nested else gains, key)
        try:
            target[key] = parse(value, current)
        except ValueError:
            problems.append(f"gain {name!r}: cannot read {value!r} as {type(current).__name__}")
    if problems:
        raise ConfigError("invalid gains:\n" + "\n".join(f"  - {p}" for p in problems))
    if nested:
        updates["cac"] = dataclasses.replace(gains.cac, **nested)
    return dataclasses.replace(config, **{field_name: dataclasses.replace(gains, **updates)})


