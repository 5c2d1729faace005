"""Property checks of derived models, returned as structured reports.

CasADi does not simplify trigonometric identities, so these checks are *numeric*: each evaluates the generated
functions at seeded random states and reports the largest residual over them, relative to the magnitudes
involved, against a stated tolerance. A report says so (``samples``), and each check is tried in the tests on a
case built to fail.

Checks on an arm (ids ``{prefix}.<name>``):

* ``mass_symmetric``            max |M - M^T| / max |M|
* ``mass_positive_definite``    lambda_min(M) > tol * lambda_max(M) at every sample
* ``mass_matrix_hessian``       M equals the Hessian in qd of the kinetic energy written from its definition
* ``skew``                      x^T (Mdot - 2C) x = 0, i.e. Mdot - 2C skew-symmetric (used by (3.13))
* ``mass_dot_fd``               Mdot against a central difference of M along qd
* ``regressor_identity``        Y phi + Y_known equals M qr_ddot + C qr_dot + G + friction, each evaluated apart
* ``jacobian_fd``               geometric Jacobian against central differences of the forward kinematics
* ``analytic_jacobian_fd``      d pose / dq against central differences of the pose
* ``jacobian_dot_fd``           Jdot against a central difference of J along qd
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field

import numpy as np

from .codegen import NumericFunction, numeric
from .symbolic.kinematics import rotation_log_error
from .symbolic.lagrange import ArmModel
from .symbolic.regressor import linear_parameter_names, regressor

_EPS = np.finfo(float).eps


@dataclass(frozen=True)
class CheckResult:
    """One check: ``passed`` when ``max_residual <= tolerance`` (unless the check defines it otherwise).

    ``finding``: the check compares the model with what the thesis *printed*; when it fails it records a finding
    about the text (expected, explained in ``detail``), not a failure of the model, and leaves a command's exit
    status alone.
    """

    id: str
    passed: bool
    max_residual: float
    tolerance: float
    detail: str
    samples: int = 0
    title: str = ""
    finding: bool = False

    @property
    def status(self) -> str:
        """'pass', 'FAIL' (a failure of the model) or 'finding' (the thesis's printed text differs)."""
        if self.passed:
            return "pass"
        return "finding" if self.finding else "FAIL"

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class CheckReport:
    """An ordered collection of checks with stable ids; ``to_json`` gives ``{"checks": [...]}``."""

    title: str
    checks: tuple[CheckResult, ...]
    meta: dict = field(default_factory=dict)

    def __getitem__(self, check_id: str) -> CheckResult:
        for c in self.checks:
            if c.id == check_id:
                return c
        raise KeyError(f"no check {check_id!r} in {self.title!r}; ids: {', '.join(c.id for c in self.checks)}")

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(c.id for c in self.checks)

    @property
    def all_passed(self) -> bool:
        """Every check passed, findings included."""
        return all(c.passed for c in self.checks)

    @property
    def failures(self) -> tuple[CheckResult, ...]:
        """The failed checks of the model (not the findings): a command exits 1 when there is one."""
        return tuple(c for c in self.checks if not c.passed and not c.finding)

    @property
    def findings(self) -> tuple[CheckResult, ...]:
        """The failed findings: places where the thesis's printed text differs from the derived model."""
        return tuple(c for c in self.checks if not c.passed and c.finding)

    @property
    def passed(self) -> bool:
        """No failure of the model (findings do not count): the exit rule of ``coopsym check``."""
        return not self.failures

    def to_dict(self) -> dict:
        return {"title": self.title, "passed": self.passed, "failures": [c.id for c in self.failures],
                "findings": [c.id for c in self.findings], "meta": self.meta,
                "checks": [dict(c.to_dict(), status=c.status) for c in self.checks]}

    def to_json(self, **kwargs) -> str:
        return json.dumps(self.to_dict(), **kwargs)

    def table(self) -> str:
        """A plain-text table, one row per check."""
        rows = [("id", "result", "max residual", "tolerance", "detail")]
        for c in self.checks:
            rows.append((c.id, c.status, f"{c.max_residual:.3g}", f"{c.tolerance:.3g}", c.detail))
        widths = [max(len(r[k]) for r in rows) for k in range(4)]
        lines = [self.title, ""]
        for r in rows:
            lines.append("  ".join(r[k].ljust(widths[k]) for k in range(4)) + "  " + r[4])
        lines += ["", self.verdict()]
        return "\n".join(lines)

    def verdict(self) -> str:
        """One line: how many checks failed and how many findings about the thesis's text were recorded."""
        n = len(self.checks)
        if self.checks and all(c.finding for c in self.checks):  # an audit of printed text: no check of a model
            return (f"{n - len(self.findings)} of {n} printed items agree with the derivation"
                    + (f"; {len(self.findings)} finding(s) about the thesis's printed text (results of the audit, "
                       f"not failures): {', '.join(c.id for c in self.findings)}" if self.findings else ""))
        text = (f"{len(self.failures)} of {n} checks FAILED: {', '.join(c.id for c in self.failures)}"
                if self.failures else f"all {n - len(self.findings)} checks of the model passed")
        if self.findings:
            text += (f"; {len(self.findings)} finding(s) about the thesis's printed text (expected, not failures): "
                     f"{', '.join(c.id for c in self.findings)}")
        return text

    def markdown(self) -> str:
        lines = ["| id | result | max residual | tolerance | detail |", "|---|---|---|---|---|"]
        for c in self.checks:
            detail = c.detail.replace("|", "\\|").replace("\n", " ")
            status = {"pass": "pass", "FAIL": "**FAIL**", "finding": "finding"}[c.status]
            lines.append(f"| `{c.id}` | {status} | {c.max_residual:.3g} | "
                         f"{c.tolerance:.3g} | {detail} |")
        return "\n".join(lines)


def _worse(worst: float, value) -> float:
    """The larger of two residuals, NaN winning (``max(0.0, nan)`` is 0.0: a NaN sample would pass unseen)."""
    value = float(value)
    if worst != worst:
        return worst
    return value if (value != value or value > worst) else worst


def result(check_id: str, residual: float, tolerance: float, detail: str, samples: int, title: str = "",
           *, passed: bool | None = None, finding: bool = False) -> CheckResult:
    """A CheckResult that passes when ``residual <= tolerance`` (NaN or inf never passes, and says so) unless
    ``passed`` is given."""
    residual = float(residual)
    if not np.isfinite(residual):
        detail = f"non-finite values (NaN or inf) in the quantities compared: {detail}"
        passed = False
    ok = bool(np.isfinite(residual) and residual <= tolerance) if passed is None else bool(passed)
    return CheckResult(check_id, ok, residual, float(tolerance), detail, samples, title, finding)


@dataclass(frozen=True)
class ArmFunctions:
    """The numeric functions the arm checks evaluate (nominal parameters)."""

    fk: NumericFunction
    jacobian: NumericFunction
    jacobian_dot: NumericFunction
    mass_matrix: NumericFunction
    mass_matrix_dot: NumericFunction
    coriolis: NumericFunction
    gravity: NumericFunction
    friction: NumericFunction
    kinetic_hessian: NumericFunction

    @classmethod
    def of(cls, model: ArmModel, *, backend: str = "vm") -> "ArmFunctions":
        return cls(**{name: numeric(model.function(name), backend=backend) for name in cls.__dataclass_fields__})


def sample_states(n: int, samples: int, seed: int) -> list[tuple[np.ndarray, ...]]:
    """Seeded random (q, qd, qr_dot, qr_ddot, x): q uniform in [-pi, pi], the rest standard normal."""
    rng = np.random.default_rng(seed)
    return [(rng.uniform(-np.pi, np.pi, n), *rng.standard_normal((4, n))) for _ in range(samples)]


def check_mass_symmetric(fns: ArmFunctions, states, prefix: str) -> CheckResult:
    worst = 0.0
    for q, *_ in states:
        M = fns.mass_matrix(q)
        worst = _worse(worst, np.abs(M - M.T).max() / max(np.abs(M).max(), 1e-300))
    tol = 100 * _EPS
    return result(f"{prefix}.mass_symmetric", worst, tol, "max |M - M^T| / max |M| over the samples",
                  len(states), "M symmetric")


def check_mass_positive_definite(fns: ArmFunctions, states, prefix: str) -> CheckResult:
    ratios = []
    for q, *_ in states:
        M = fns.mass_matrix(q)
        if not np.all(np.isfinite(M)):
            ratios.append(np.nan)
            continue
        eig = np.linalg.eigvalsh(0.5 * (M + M.T))
        ratios.append(eig[0] / max(abs(eig[-1]), 1e-300))
    worst = float(np.min(ratios))  # NaN propagates (the builtin min would drop it)
    tol = 1e-12
    return result(
        f"{prefix}.mass_positive_definite", _worse(0.0, -worst), 0.0,
        f"min over samples of lambda_min(M) / lambda_max(M) = {worst:.4g} (must exceed {tol:g})",
        len(states), "M positive definite", passed=worst > tol,
    )


def check_mass_matrix_hessian(fns: ArmFunctions, states, prefix: str) -> CheckResult:
    worst = 0.0
    for q, qd, *_ in states:
        M = fns.mass_matrix(q)
        worst = _worse(worst, np.abs(fns.kinetic_hessian(q, qd) - M).max() / max(np.abs(M).max(), 1e-300))
    return result(f"{prefix}.mass_matrix_hessian", worst, 1e3 * _EPS,
                  "max |d^2 T / d qd^2 - M| / max |M|, T from the link velocities (not from M)", len(states),
                  "M is the Hessian of T")


def check_skew(fns: ArmFunctions, states, prefix: str, *, coriolis=None) -> CheckResult:
    """x^T (Mdot - 2C) x = 0 for all x; residual max |N + N^T| / (max |Mdot| + 2 max |C|), N = Mdot - 2C."""
    coriolis = coriolis or fns.coriolis
    worst = 0.0
    for q, qd, *_ in states:
        Md = fns.mass_matrix_dot(q, qd)
        C = coriolis(q, qd)
        N = Md - 2 * C
        worst = _worse(worst, np.abs(N + N.T).max() / max(np.abs(Md).max() + 2 * np.abs(C).max(), 1e-300))
    return result(f"{prefix}.skew", worst, 1e3 * _EPS,
                  "max |N + N^T| / (|Mdot| + 2|C|), N = Mdot - 2C: x^T N x = 0 for every x", len(states),
                  "Mdot - 2C skew-symmetric")


def check_mass_dot_fd(fns: ArmFunctions, states, prefix: str, h: float = 1e-6) -> CheckResult:
    worst = 0.0
    for q, qd, *_ in states:
        fd = (fns.mass_matrix(q + h * qd) - fns.mass_matrix(q - h * qd)) / (2 * h)
        Md = fns.mass_matrix_dot(q, qd)
        worst = _worse(worst, np.abs(fd - Md).max() / max(np.abs(fns.mass_matrix(q)).max() * np.abs(qd).max(), 1e-300))
    return result(f"{prefix}.mass_dot_fd", worst, 1e-6,
                  f"central difference of M along qd, step {h:g}: error O(h^2) + O(eps/h)", len(states),
                  "Mdot matches finite differences")


def check_jacobian_fd(fns: ArmFunctions, states, prefix: str, h: float = 1e-6) -> CheckResult:
    worst = 0.0
    for q, *_ in states:
        J, _ = fns.jacobian(q)
        fd = np.zeros_like(J)
        for j in range(q.size):
            e = np.zeros(q.size)
            e[j] = h
            Tp, _ = fns.fk(q + e)
            Tm, _ = fns.fk(q - e)
            fd[:3, j] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
            fd[3:, j] = rotation_log_error(Tp[:3, :3], Tm[:3, :3]) / (2 * h)
        worst = _worse(worst, np.abs(fd - J).max() / max(np.abs(J).max(), 1.0))
    return result(f"{prefix}.jacobian_fd", worst, 1e-6,
                  f"geometric J vs central differences of FK (position; rotation via log), step {h:g}",
                  len(states), "Jacobian matches finite differences")


def check_analytic_jacobian_fd(fns: ArmFunctions, states, prefix: str, h: float = 1e-6) -> CheckResult:
    worst = 0.0
    for q, *_ in states:
        _, Ja = fns.jacobian(q)
        fd = np.zeros_like(Ja)
        for j in range(q.size):
            e = np.zeros(q.size)
            e[j] = h
            fd[:, j] = (fns.fk(q + e)[1] - fns.fk(q - e)[1]) / (2 * h)
        worst = _worse(worst, np.abs(fd - Ja).max() / max(np.abs(Ja).max(), 1.0))
    return result(f"{prefix}.analytic_jacobian_fd", worst, 1e-6,
                  f"d pose / dq vs central differences of the pose, step {h:g}", len(states),
                  "analytic Jacobian matches finite differences")


def check_jacobian_dot_fd(fns: ArmFunctions, states, prefix: str, h: float = 1e-6) -> CheckResult:
    """Jdot and the analytic Jadot against a central difference of J (Ja) along qd, Richardson-extrapolated from
    steps h and h/2 (error O(h^4) + O(eps/h)), each relative to its own magnitudes: max(|J| max |qd|, |Jdot|).

    Both matter on spatial arms: Ja is the derivative of the ZYX Euler angles, which grows like 1/cos(pitch) and
    Jadot like 1/cos(pitch)^2 near the angles' singularity, while J stays bounded. Measured relative to
    |J| |qd| with one step (as before), valid random-axis chains failed near it (20 links: 1.4e-6 at
    cos(pitch) = 0.08 over 2000 random states; 200 links: 3e-5 over 40; 8 links at cos(pitch) = 0.001: 1.2),
    the geometric part at 1e-9; as here, 2e-9 at cos(pitch) = 0.001 (tests/test_bad_input.py)."""
    worst = 0.0
    for q, qd, *_ in states:
        J, Ja = fns.jacobian(q)
        derivatives = fns.jacobian_dot(q, qd)
        central = [[(p - m) / (2 * step) for p, m in zip(fns.jacobian(q + step * qd), fns.jacobian(q - step * qd))]
                   for step in (h, h / 2)]
        speed = np.abs(qd).max()
        for k, (jac, exact) in enumerate(zip((J, Ja), derivatives)):
            fd = (4 * central[1][k] - central[0][k]) / 3
            scale = max(np.abs(jac).max() * speed, np.abs(exact).max(), 1.0)
            worst = _worse(worst, np.abs(fd - exact).max() / scale)
    return result(f"{prefix}.jacobian_dot_fd", worst, 1e-6,
                  f"Jdot (geometric and analytic) vs central differences of J along qd, steps {h:g} and {h / 2:g} "
                  f"extrapolated, relative to max(|J| max |qd|, |Jdot|) (Ja, Jadot for the analytic)", len(states),
                  "Jdot matches finite differences")


def check_regressor_identity(model: ArmModel, fns: ArmFunctions, states, prefix: str, names=None,
                             *, backend: str = "vm") -> CheckResult:
    names = linear_parameter_names(model) if names is None else tuple(names)
    reg = regressor(model, names)
    yf = numeric(reg.function(), backend=backend)
    worst = 0.0
    for q, qd, qr_dot, qr_ddot, _ in states:
        Y, Yk = yf(q, qd, qr_dot, qr_ddot)
        lhs = Y @ reg.phi_nominal + Yk
        rhs = (fns.mass_matrix(q) @ qr_ddot + fns.coriolis(q, qd) @ qr_dot + fns.gravity(q)
               + fns.friction(qd, qr_dot))
        worst = _worse(worst, np.abs(lhs - rhs).max() / max(np.abs(rhs).max(), 1.0))
    return result(f"{prefix}.regressor_identity", worst, 1e3 * _EPS,
                  f"Y phi + Y_known vs M qr_ddot + C qr_dot + G + friction; phi = {', '.join(names)}",
                  len(states), "Y phi identity")


def arm_checks(model: ArmModel, *, samples: int = 20, seed: int = 0, prefix: str = "arm",
               regressor_names=None, backend: str = "vm") -> CheckReport:
    """Every property check of an arm, at ``samples`` seeded random states."""
    fns = ArmFunctions.of(model, backend=backend)
    states = sample_states(model.dof, samples, seed)
    with np.errstate(invalid="ignore", over="ignore"):  # a model that evaluates to NaN fails, named, not warned
        checks = _arm_checks(model, fns, states, prefix, regressor_names, backend)
    meta = {"model": model.name, "dof": model.dof, "samples": samples, "seed": seed,
            "note": "numeric checks at seeded random states (CasADi does not simplify trigonometric identities)"}
    return CheckReport(f"property checks of {model.name!r} ({samples} random states, seed {seed})", checks, meta)


def _arm_checks(model, fns, states, prefix, regressor_names, backend) -> tuple[CheckResult, ...]:
    return (
        check_mass_symmetric(fns, states, prefix),
        check_mass_positive_definite(fns, states, prefix),
        check_mass_matrix_hessian(fns, states, prefix),
        check_skew(fns, states, prefix),
        check_mass_dot_fd(fns, states, prefix),
        check_regressor_identity(model, fns, states, prefix, regressor_names, backend=backend),
        check_jacobian_fd(fns, states, prefix),
        check_analytic_jacobian_fd(fns, states, prefix),
        check_jacobian_dot_fd(fns, states, prefix),
    )
