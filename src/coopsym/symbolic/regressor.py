"""Linear-in-parameters regressors, derived automatically, and base (minimal) parameters.

For a chosen subset phi of an arm's named parameters (others fixed at their nominal values)::

    M(q) qr_ddot + C(q, qd) qr_dot + G(q) + F_v qr_dot + F_c sgn(qd) = Y_known + Y(q, qd, qr_dot, qr_ddot) phi

(the form of (3.15) and of the CAC's (4.17), with ``Q = C + F_v`` multiplying the reference velocity and the
Coulomb term of ``W`` on the measured velocity). ``Y = d tau / d phi`` by automatic differentiation;
``Y_known = tau(phi = 0)``. Linearity is verified, not assumed: a structural dependence of ``Y`` on phi is
evaluated numerically at random states and parameter values, and any parameter in which the dynamics are
nonlinear is named in a :class:`~coopsym.errors.NonlinearParameterError`.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import NonlinearParameterError
from .lagrange import BARYCENTRIC_SUFFIXES, ArmModel

_LINEAR_SUFFIXES = {"mass", "ixx", "iyy", "izz", "ixy", "ixz", "iyz", "inertia", "viscous", "coulomb",
                    *BARYCENTRIC_SUFFIXES}


def linear_parameter_names(model: ArmModel) -> tuple[str, ...]:
    """The parameters the dynamics are linear in by construction: masses, inertias, rotor inertias, friction.

    (Geometry and, in the physical parameterization, centres of mass enter nonlinearly.)
    """
    return tuple(n for n in model.params.names if n.rsplit(".", 1)[1] in _LINEAR_SUFFIXES)


@dataclass(frozen=True)
class Regressor:
    """``tau = Y_known + Y phi``; SX expressions in q, qd, qr_dot, qr_ddot (each (n, 1)) and ``extra`` inputs
    (the decentralized model's load share c).

    Attributes
    ----------
    names : tuple of str, the parameters in phi (length p)
    phi : SX (p, 1) their symbols;  phi_nominal : ndarray (p,)
    Y : SX (n, p);  Y_known : SX (n, 1)
    extra : tuple of (name, SX) further inputs of :meth:`function`
    """

    model_name: str
    names: tuple[str, ...]
    phi: ca.SX
    phi_nominal: np.ndarray
    q: ca.SX
    qd: ca.SX
    qr_dot: ca.SX
    qr_ddot: ca.SX
    Y: ca.SX
    Y_known: ca.SX
    extra: tuple = ()

    def function(self) -> ca.Function:
        """``{model}_regressor``: (q, qd, qr_dot, qr_ddot[, c]) -> (Y, Y_known)."""
        return ca.Function(
            f"{self.model_name}_regressor",
            [self.q, self.qd, self.qr_dot, self.qr_ddot, *[s for _, s in self.extra]],
            [self.Y, self.Y_known],
            ["q", "qd", "qr_dot", "qr_ddot", *[n for n, _ in self.extra]],
            ["Y", "Y_known"],
        )


def random_states(n: int, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` random (q, qd, qr_dot, qr_ddot) stacked as rows of shape (count, 4n): q in [-pi, pi]."""
    q = rng.uniform(-np.pi, np.pi, (count, n))
    rest = rng.normal(0.0, 1.0, (count, 3 * n))
    return np.hstack([q, rest])


def _random_extra(extra, rng: np.random.Generator) -> list[np.ndarray]:
    """Values for extra inputs: a load share c in (0.2, 0.8) per component."""
    return [rng.uniform(0.2, 0.8, sym.shape[0]) for _, sym in extra]


def regressor(model, names, *, samples: int = 6, seed: int = 0) -> Regressor:
    """The regressor of ``model`` (an :class:`ArmModel` or a decentralized model) with respect to ``names``.

    Raises
    ------
    ModelError
        for unknown names (listing the valid ones);
    NonlinearParameterError
        naming every parameter the dynamics are nonlinear in.
    """
    names = tuple(names)
    idx = model.params.indices(names)
    n = model.dof
    extra = tuple(model.extra_inputs)
    qr_dot = ca.SX.sym("qr_dot", n)
    qr_ddot = ca.SX.sym("qr_ddot", n)
    if _recursive_applies(model, names):
        return _recursive_regressor(model, names, idx, qr_dot, qr_ddot)
    phi = model.params.column(idx)
    tau = model.nominal(model.reference_torque(qr_dot, qr_ddot), keep=names)
    Y = ca.jacobian(tau, phi)

    suspects = [k for k in range(len(names)) if ca.depends_on(Y, phi[k])] if ca.depends_on(Y, phi) else []
    nonlinear: list[str] = []
    products: list[tuple[str, str]] = []
    if suspects:
        rng = np.random.default_rng(seed)
        hess = ca.jacobian(ca.reshape(Y, -1, 1), phi)
        fn = ca.Function("regressor_second_derivative",
                         [model.q, model.qd, qr_dot, qr_ddot, *[s for _, s in extra], phi], [hess, Y])
        nominal = model.params.nominal[idx]
        p_count = len(names)
        worst = np.zeros((p_count, p_count))  # max |d^2 tau / d phi_j d phi_k| over samples
        y_scale = 1.0
        for s in random_states(n, samples, rng):
            p = nominal * (1.0 + 0.3 * rng.standard_normal(p_count)) + 0.1 * rng.standard_normal(p_count)
            h, y = fn(*np.split(s, 4), *_random_extra(extra, rng), p)
            h = np.abs(np.array(h)).reshape(n, p_count, p_count, order="F")
            worst = np.maximum(worst, h.max(axis=0))
            y_scale = max(y_scale, float(np.abs(np.array(y)).max()))
        # A genuine nonlinearity has second derivatives of the order of Y itself; cancellations leave round-off.
        hit = worst > 1e-8 * y_scale
        nonlinear = [names[k] for k in range(p_count) if hit[k, k]]
        products = [(names[j], names[k]) for j in range(p_count) for k in range(j + 1, p_count)
                    if hit[j, k] and not hit[j, j] and not hit[k, k]]
    if nonlinear or products:
        raise NonlinearParameterError(nonlinear, products)
    phi_nominal = model.params.nominal[idx]
    if suspects:  # dependences that cancel numerically: evaluate them at the nominal values
        Y = ca.substitute(Y, phi, ca.SX(phi_nominal))
    Y_known = ca.substitute(tau, phi, ca.SX.zeros(len(names)))
    return Regressor(model.name, names, phi, phi_nominal, model.q, model.qd, qr_dot, qr_ddot, Y, Y_known, extra)


def _recursive_applies(model, names) -> bool:
    """The recursive regressor serves a lone arm of the recursive route in barycentric parameters, for names
    among the barycentric, friction and rotor parameters (all linear by construction)."""
    return (isinstance(model, ArmModel) and model.recursive is not None and model.inertial == "barycentric"
            and all(nm.rsplit(".", 1)[-1] in _LINEAR_SUFFIXES for nm in names))


def _recursive_regressor(model: ArmModel, names, idx, qr_dot: ca.SX, qr_ddot: ca.SX) -> Regressor:
    """Y from :meth:`RecursiveChain.regressor` for the rigid bodies' columns; the friction and rotor columns
    (a few entries each) by differentiating their small torque; Y_known the unselected columns times their
    nominal values."""
    body_names = [f"{link.name}.{s}" for link in model.description.links for s in BARYCENTRIC_SUFFIXES]
    body_col = {nm: k for k, nm in enumerate(body_names)}
    Y_body = model.nominal(model.recursive.regressor(model.qd, qr_dot, qr_ddot))  # geometry at its nominal
    others = [nm for nm in names if nm not in body_col]
    phi_o = ca.vertcat(*[model.params.symbol(nm) for nm in others]) if others else ca.SX(0, 1)
    rest = model.nominal(model.rotor_torque(qr_ddot) + model.friction(qr_dot), keep=others)
    Y_rest = ca.jacobian(rest, phi_o)
    columns = {nm: Y_body[:, body_col[nm]] for nm in names if nm in body_col}
    columns.update({nm: Y_rest[:, k] for k, nm in enumerate(others)})
    Y = ca.horzcat(*[columns[nm] for nm in names]) if names else ca.SX(model.dof, 0)
    unselected = [k for k, nm in enumerate(body_names) if nm not in set(names)]
    pi = model.params.nominal[model.params.indices([body_names[k] for k in unselected])]
    Y_known = ca.mtimes(Y_body[:, unselected], ca.SX(pi)) + ca.substitute(rest, phi_o, ca.SX.zeros(len(others)))
    phi = ca.vertcat(*[model.params.symbols[k] for k in idx]) if idx else ca.SX(0, 1)
    return Regressor(model.name, names, phi, model.params.nominal[idx], model.q, model.qd, qr_dot, qr_ddot, Y,
                     Y_known, ())


@dataclass(frozen=True)
class BaseParameters:
    """Base (identifiable) parameters found by rank-revealing QR of stacked regressors.

    ``phi_base = phi[base] + beta @ phi[dependent]``; parameters in ``no_effect`` do not enter the dynamics.

    Attributes
    ----------
    names : tuple of str, every parameter considered
    base : tuple of str (length r);  dependent : tuple of str;  no_effect : tuple of str
    beta : ndarray (r, len(dependent))
    rank : int;  samples : int, states stacked;  tolerance : float, relative pivot threshold
    """

    names: tuple[str, ...]
    base: tuple[str, ...]
    dependent: tuple[str, ...]
    no_effect: tuple[str, ...]
    beta: np.ndarray
    rank: int
    samples: int
    tolerance: float

    def regrouping(self, *, digits: int = 6) -> list[str]:
        """One line per base parameter, e.g. ``link2.izz + 1*column.inertia + 0.0272*link3.mass``."""
        lines = []
        for i, name in enumerate(self.base):
            terms = [name]
            for j, dep in enumerate(self.dependent):
                coef = self.beta[i, j]
                if abs(coef) > 10.0 ** (-digits):
                    terms.append(f"{coef:+.{digits}g}*{dep}")
            lines.append(" ".join(terms))
        return lines

    def values(self, phi: dict[str, float]) -> np.ndarray:
        """Base-parameter values for full parameter values ``phi`` (a dict by name)."""
        pb = np.array([phi[n] for n in self.base])
        pd = np.array([phi[n] for n in self.dependent]) if self.dependent else np.zeros(0)
        return pb + self.beta @ pd


def stacked_regressor(reg: Regressor, states: np.ndarray) -> np.ndarray:
    """Y at each state row (q, qd, qr_dot, qr_ddot), stacked to shape (count * n, p)."""
    fn = reg.function()
    count = states.shape[0]
    mapped = fn.map(count)
    n = reg.q.shape[0]
    args = [states[:, k * n : (k + 1) * n].T for k in range(4)]
    Y = np.array(mapped(*args)[0])  # (n, count * p), horizontally concatenated
    p = len(reg.names)
    return Y.reshape(n, p, count, order="F").transpose(2, 0, 1).reshape(count * n, p)


def base_parameters(model: ArmModel, names=None, *, samples: int = 200, seed: int = 0,
                    tolerance: float = 1e-9) -> BaseParameters:
    """Base parameters of ``model`` over ``names`` (default: :func:`linear_parameter_names`).

    Stacks the regressor at ``samples`` seeded random states and takes a column-pivoted QR; a pivot smaller than
    ``tolerance`` times the largest is treated as zero. Numeric, hence sampled: it is exact for generic states.
    """
    names = linear_parameter_names(model) if names is None else tuple(names)
    reg = regressor(model, names, seed=seed)
    W = stacked_regressor(reg, random_states(model.dof, samples, np.random.default_rng(seed)))
    col_norm = np.linalg.norm(W, axis=0)
    top = max(col_norm.max(), 1e-300)
    alive = [k for k in range(len(names)) if col_norm[k] > tolerance * top]
    no_effect = tuple(names[k] for k in range(len(names)) if k not in alive)
    Wa = W[:, alive]
    import scipy.linalg  # here, not at the top: it is ~40 % of `import coopsym`'s CPU (benchmarks/startup.py)

    _, R, piv = scipy.linalg.qr(Wa, mode="economic", pivoting=True)
    diag = np.abs(np.diag(R))
    rank = int(np.sum(diag > tolerance * diag[0])) if diag.size else 0
    beta = scipy.linalg.solve_triangular(R[:rank, :rank], R[:rank, rank:]) if rank else np.zeros((0, 0))
    base = tuple(names[alive[k]] for k in piv[:rank])
    dependent = tuple(names[alive[k]] for k in piv[rank:])
    return BaseParameters(names, base, dependent, no_effect, beta, rank, samples, tolerance)
