"""Numeric inverse kinematics of any derived arm: ``model.pose(q) = target`` (nominal parameters).

Damped Newton (Levenberg-Marquardt, Nielsen's damping update) on the analytic Jacobian ``J_phi = d pose / d q``:

    dq = J^T (J J^T + lambda I)^-1 e = V diag(s / (s^2 + lambda)) U^T e,      e = target - pose(q)

computed from the SVD of J, so one formula serves square, redundant (n > k: as lambda -> 0 the step tends to the
minimum-norm step J^+ e) and deficient Jacobians. The orientation components of ``e`` (planar psi; spatial
roll, pitch, yaw) are wrapped to (-pi, pi], so a pose is reached modulo full turns. The first start is ``q0``
(zeros if not given); when it does not converge, restarts follow from random configurations drawn with a fixed
seed (0), so the result is deterministic.

Failures are :class:`~coopsym.errors.ModelError` (context ``'inverse kinematics'``), never NaN:

* *unreachable*: no start converged; the message gives the best residual reached (and, for planar arms with
  revolute joints only, the target's distance from the first joint axis against the sum of the link lengths);
* *singular*: a start converged, but ``J_phi`` at the solution has rank < k0 = dim(pose)
  (``sigma_min / sigma_max < singular_tol``), which Assumption 4.3.1 rules out.

The numeric function ``q -> (pose, J_phi)`` is built once per model and kept in this module's memo
(``_KINEMATICS``, keyed by the model object; the model itself is never written to).
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ..errors import ModelError
from .lagrange import ArmModel

__all__ = ["solve_ik", "check_nonsingular", "sigma_ratio"]

_CONTEXT = "inverse kinematics"
_RESTARTS = 10  # random starts after the first one
_SEED = 0
_POLISH = 10  # extra steps after convergence (see _newton)


# id(model) -> (model, Function); the model is kept so that its id is not reused while the entry lives.
_KINEMATICS: dict[int, tuple[ArmModel, ca.Function]] = {}


def _kinematics(model: ArmModel) -> ca.Function:
    """``q -> (pose, J_analytic)`` on nominal parameters, built on first use and memoized here."""
    entry = _KINEMATICS.get(id(model))
    if entry is None or entry[0] is not model:
        pose, jac = model.nominal(model.pose, model.J_analytic)
        fn = ca.Function(f"{model.name}_ik", [model.q], [pose, ca.densify(jac)], ["q"], ["pose", "J_analytic"])
        entry = _KINEMATICS[id(model)] = (model, fn)
    return entry[1]


def _angular_rows(model: ArmModel) -> list[int]:
    return [2] if model.pose_kind == "planar" else [3, 4, 5]


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Angles wrapped to (-pi, pi]."""
    return math.pi - np.mod(math.pi - angle, 2.0 * math.pi)


def _fmt(values) -> str:
    return "(" + ", ".join(f"{float(v):.6g}" for v in np.ravel(values)) + ")"


def _label(model: ArmModel, arm_label: str | None) -> str:
    return str(arm_label) if arm_label is not None else f"arm {model.name!r}"


def _vector(value, size: int, what: str) -> np.ndarray:
    """``value`` as a finite float vector of ``size`` entries, else ModelError('<what>, got ...')."""
    try:
        vec = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        vec = None
    if vec is None or vec.shape != (size,) or not np.all(np.isfinite(vec)):
        raise ModelError(f"{what}, got {value!r}", context=_CONTEXT)
    return vec


def _evaluate(fn: ca.Function, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pose, jac = fn(q)
    return np.asarray(pose, float).ravel(), np.asarray(jac, float)


def _rank(jac: np.ndarray, singular_tol: float) -> tuple[int, float]:
    """(numerical rank of J_phi, sigma_min / sigma_max); the ratio is 0 when J has fewer columns than rows."""
    s = np.linalg.svd(jac, compute_uv=False)
    k = jac.shape[0]
    if s.size == 0 or s[0] == 0.0:
        return 0, 0.0
    ratio = float(s[-1] / s[0]) if s.size >= k else 0.0
    return int(np.sum(s / s[0] >= singular_tol)), ratio


def _singular_problem(model: ArmModel, q: np.ndarray, jac: np.ndarray, singular_tol: float,
                      arm_label: str | None, pose: np.ndarray | None = None) -> str | None:
    rank, ratio = _rank(jac, singular_tol)
    k = jac.shape[0]
    if rank >= k:
        return None
    where = f" for pose {_fmt(pose)}" if pose is not None else ""
    return (f"{_label(model, arm_label)}{where}: configuration q = {_fmt(q)} is singular "
            f"(rank J_phi = {rank} < k0 = {k}; sigma_min / sigma_max = {ratio:.3g} < {singular_tol:g}), "
            f"violating Assumption 4.3.1 (J_phi of full rank k0)")


def _planar_reach(model: ArmModel, target: np.ndarray) -> str:
    """For a planar arm whose joints are all revolute: the target's distance from the first joint axis and the
    sum of the link lengths (an upper bound on the reach); '' otherwise."""
    desc = model.description
    if model.pose_kind != "planar" or any(lk.joint.type == "prismatic" for lk in desc.links):
        return ""
    first = next(k for k, lk in enumerate(desc.links) if lk.joint.movable)
    # The first joint's axis: the base origin, then the fixed offsets up to and including its own (about z only).
    axis_point, angle = np.array(desc.base.xyz[:2], float), desc.base.rpy[2]
    for link in desc.links[: first + 1]:
        x, y = link.joint.origin.xyz[:2]
        axis_point += np.array([math.cos(angle) * x - math.sin(angle) * y, math.sin(angle) * x + math.cos(angle) * y])
        angle += link.joint.origin.rpy[2]
    lengths = sum(float(np.hypot(*lk.joint.origin.xyz[:2])) for lk in desc.links[first + 1:])
    lengths += float(np.hypot(*desc.tool.xyz[:2]))
    dist = float(np.hypot(*(target[:2] - axis_point)))
    verdict = "out of reach: " if dist > lengths * (1 + 1e-12) else ""
    return (f"; {verdict}its distance {dist:.6g} m from the first joint axis at {_fmt(axis_point)} "
            f"{'exceeds' if verdict else 'is within'} the sum of the link lengths {lengths:.6g} m")


def _newton(fn: ca.Function, target: np.ndarray, q: np.ndarray, angular: list[int], tol: float,
            max_iter: int) -> tuple[np.ndarray, np.ndarray, float, bool]:
    """One damped-Newton run from ``q``: (q, J at q, residual norm, converged)."""

    def error(pose: np.ndarray) -> np.ndarray:
        e = target - pose
        e[angular] = _wrap(e[angular])
        return e

    pose, jac = _evaluate(fn, q)
    if not (np.all(np.isfinite(pose)) and np.all(np.isfinite(jac))):
        return q, jac, math.inf, False
    e = error(pose)
    err = float(np.linalg.norm(e))
    lam, nu = None, 2.0
    converged, polished = False, 0
    for it in range(max_iter + _POLISH):
        if err <= tol:
            # Converged; a few more steps while |e| still decreases take q to round-off, so that the rank test
            # at a singular solution (where |q - q*| ~ sqrt(|e|)) sees sigma_min at its true size.
            converged = True
            if polished >= _POLISH:
                break
            polished += 1
        elif it >= max_iter:
            break
        u, s, vt = np.linalg.svd(jac, full_matrices=False)
        s0 = float(s[0]) if s.size else 0.0
        if lam is None:
            lam = 1e-3 * s0 * s0 if s0 > 0 else 1e-3
        lam = max(lam, 1e-24 * s0 * s0, 1e-300)
        step = vt.T @ (s / (s * s + lam) * (u.T @ e))
        predicted = err * err - float(np.linalg.norm(e - jac @ step)) ** 2
        if not np.all(np.isfinite(step)) or predicted <= 0.0 or \
                float(np.linalg.norm(step)) <= 1e-15 * (1.0 + float(np.linalg.norm(q))):
            break  # stationary: a local minimum of |e| (or round-off)
        q_new = q + step
        pose_new, jac_new = _evaluate(fn, q_new)
        rho = -1.0
        if np.all(np.isfinite(pose_new)) and np.all(np.isfinite(jac_new)):
            e_new = error(pose_new)
            err_new = float(np.linalg.norm(e_new))
            rho = (err * err - err_new * err_new) / predicted
        if rho > 0.0:
            q, jac, e, err = q_new, jac_new, e_new, err_new
            lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            nu = 2.0
        elif converged:
            break
        else:
            lam *= nu
            nu *= 2.0
    return q, jac, err, converged or err <= tol


def solve_ik(model: ArmModel, target_pose, *, q0=None, arm_label: str | None = None, tol: float = 1e-12,
             max_iter: int = 100, singular_tol: float = 1e-6, restarts: int = _RESTARTS) -> np.ndarray:
    """Joint coordinates q (n,) with ``model.pose(q) = target_pose`` (angles modulo 2 pi), nominal parameters.

    Parameters
    ----------
    model : ArmModel
    target_pose : (k,) array: (x, y, psi) for planar arms, (x, y, z, roll, pitch, yaw) for spatial ones
    q0 : (n,) array, the first start (default zeros); the solution found is the one this start's Newton path
        leads to, so q0 picks the branch (elbow up / down, ...)
    arm_label : name used in error messages (default ``model.name``)
    tol : convergence tolerance on |e|_2, e = target - pose (orientation components wrapped)
    max_iter : iterations per start
    singular_tol : J_phi counts as singular when sigma_min / sigma_max < singular_tol
    restarts : random starts (seed 0, q uniform in [-pi, pi]^n) tried when the first start fails

    Raises
    ------
    ModelError
        The pose is unreachable (no start converged), or the solution is singular (Assumption 4.3.1).
    """
    n, k = model.dof, model.pose.shape[0]
    label = _label(model, arm_label)
    names = "x, y, psi" if model.pose_kind == "planar" else "x, y, z, roll, pitch, yaw"
    target = _vector(target_pose, k, f"{label}: target pose must be {k} finite numbers ({names})")
    start = np.zeros(n) if q0 is None else _vector(q0, n, f"{label}: q0 must be {n} finite numbers")
    fn = _kinematics(model)
    angular = _angular_rows(model)
    rng = np.random.default_rng(_SEED)
    best_q, best_err = start, math.inf
    for attempt in range(1 + max(0, int(restarts))):
        q_start = start if attempt == 0 else rng.uniform(-math.pi, math.pi, n)
        q, jac, err, converged = _newton(fn, target, q_start.copy(), angular, tol, max_iter)
        if converged:
            problem = _singular_problem(model, q, jac, singular_tol, arm_label, target)
            if problem:
                raise ModelError(problem, context=_CONTEXT)
            return q
        if err < best_err:
            best_q, best_err = q, err
    reached = _evaluate(fn, best_q)[0] if math.isfinite(best_err) else None
    closest = f", at q = {_fmt(best_q)} (pose {_fmt(reached)})" if reached is not None else ""
    raise ModelError(
        f"{label}: pose {_fmt(target)} is unreachable: no start of damped Newton converged to |e| <= {tol:g} "
        f"in {1 + max(0, int(restarts))} starts of {max_iter} iterations; best residual |e| = {best_err:.3g}"
        f"{closest}{_planar_reach(model, target)}",
        context=_CONTEXT,
    )


def check_nonsingular(model: ArmModel, q, *, arm_label: str | None = None, singular_tol: float = 1e-6) -> None:
    """Raise :class:`ModelError` when J_phi(q) has rank < k0 = dim(pose) (Assumption 4.3.1); else return None."""
    qv = _vector(q, model.dof, f"{_label(model, arm_label)}: q must be {model.dof} finite numbers")
    _, jac = _evaluate(_kinematics(model), qv)
    problem = _singular_problem(model, qv, jac, singular_tol, arm_label)
    if problem:
        raise ModelError(problem, context=_CONTEXT)


def sigma_ratio(model: ArmModel, q) -> float:
    """sigma_min / sigma_max of J_phi(q) (the analytic Jacobian of the arm's pose): the margin to the
    singularity that Assumption 4.3.1 rules out (0 when J has fewer columns than rows)."""
    qv = _vector(q, model.dof, f"{_label(model, None)}: q must be {model.dof} finite numbers")
    _, jac = _evaluate(_kinematics(model), qv)
    return _rank(jac, 0.0)[1]
