"""Fast (vibration) controllers: torque τf from the boundary-layer state η = δ − δ̄, η̇ = δ̇.

* :func:`backstepping_torque`: the paper's law (§IV-B) as it intends it.
* :func:`lqr_schedule` / :func:`scheduled_feedback`: an LQR on the real-time boundary layer
  of :class:`~tlfm_ros.control.perturbation.SingularPerturbation`, scheduled on θ2.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit
from numba.extending import overload

from tlfm_ros.control.perturbation import SingularPerturbation, slow_terms


@njit(cache=True)
def backstepping_torque(eta, eta_dot, M, stiffness, epsilon, A1, A2, cancel, cross):
    """The paper's backstepping fast law (33)–(43), z_d = 0, mapped to real time.

    With z1 = η/ε, z2 = η̇/√ε (fast time τ = t/√ε), e1f = −z1, the virtual control
    v_d = A1 e1f (the printed (39) is circular) and (43) as printed give
    τf = R_f⁺ (Q_f z1 − A1 A2 z1 − (A1 + A2) z2),  Q_f = P̄22 K_t, R_f = P̄21 (4×2, so R_f⁺ is
    the least-squares pseudo-inverse). ``M`` is M(θ2, δ = 0); ``stiffness`` the modal K.
    ``cancel`` = False drops the Q_f z1 term (a variant, not the paper's law); ``cross`` = True
    adds the +e1f inside (43) that standard two-step backstepping has (it makes (44) exact):
    A1 A2 becomes A1 A2 + 1.
    """
    P = np.linalg.inv(M)
    P21 = np.ascontiguousarray(P[2:, :2])
    P22 = np.ascontiguousarray(P[2:, 2:])
    z1 = eta / epsilon
    z2 = eta_dot / np.sqrt(epsilon)
    Qz1 = P22 @ (stiffness * epsilon * z1) if cancel else np.zeros_like(z1)
    k1 = A1 * A2 + (1.0 if cross else 0.0)
    return np.linalg.pinv(P21) @ (Qz1 - k1 * z1 - (A1 + A2) * z2)


def lqr_gain(sp: SingularPerturbation, theta2: float, q_deflection: float, q_rate: float,
             r_torque) -> np.ndarray:
    """LQR gain (2, 2m) of the damped real-time boundary layer at θ2 (scipy Riccati)."""
    from scipy.linalg import solve_continuous_are   # ≈0.3 s to import: only for this law

    A, B = sp.boundary_layer(theta2)
    m = len(sp.K)
    Q = np.diag(np.concatenate([np.full(m, q_deflection), np.full(m, q_rate)]))
    R = np.diag(np.asarray(r_torque, float))
    X = solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ X)


def lqr_schedule(sp: SingularPerturbation, q_deflection, q_rate, r_torque, points):
    """Gains on a uniform θ2 grid over [−π, π]: (grid (G,), gains (G, 2, 2m))."""
    grid = np.linspace(-np.pi, np.pi, int(points))
    gains = np.array([lqr_gain(sp, t, q_deflection, q_rate, r_torque) for t in grid])
    return grid, gains


@njit(cache=True)
def scheduled_feedback(theta2, eta, eta_dot, grid, gains):
    """τf = −K(θ2) [η; η̇], K linearly interpolated on the periodic θ2 grid."""
    t = (theta2 + np.pi) % (2.0 * np.pi) - np.pi
    step = grid[1] - grid[0]
    i = min(int((t - grid[0]) / step), grid.shape[0] - 2)
    w = (t - grid[i]) / step
    K = (1.0 - w) * gains[i] + w * gains[i + 1]
    m = eta.shape[0]
    z = np.empty(2 * m)  # [η; η̇]
    z[:m] = eta
    z[m:] = eta_dot
    return -(K @ z)


# --- the laws selected by their gain record, (θ, θ̇, η, η̇, gains, model) -> τf

class NoGains(NamedTuple):
    """The gains of the law that does nothing (slow-only)."""

    joints: int


class BacksteppingGains(NamedTuple):
    """The paper's fast law: modal stiffness K (m), ε, A1, A2, whether Q_f z1 is kept and
    whether the +e1f of standard backstepping is added."""

    stiffness: np.ndarray
    epsilon: float
    A1: float
    A2: float
    cancel: bool
    cross: bool


class LqrSchedule(NamedTuple):
    """LQR gains on a uniform θ2 grid over [−π, π]: grid (G,), gains (G, 2, 2m)."""

    grid: np.ndarray
    gains: np.ndarray


#: gain record type -> its compiled law (θ, θ̇, η, η̇, gains, model) -> τf
KERNELS: dict[type, object] = {}


def register(record: type, kernel) -> None:
    """Make ``kernel`` (an njit function of (θ, θ̇, η, η̇, gains, model) -> τf, N m, with
    η = δ − δ̄) the compiled law of gain records of type ``record`` (a NamedTuple class), as
    :func:`tlfm_ros.control.slow.register` does for slow laws."""
    KERNELS[record] = kernel


@njit(cache=True)
def _none(theta, theta_dot, eta, eta_dot, gains, model):
    return np.zeros(gains.joints)


@njit(cache=True)
def _backstepping(theta, theta_dot, eta, eta_dot, gains, model):
    M, _ = slow_terms(theta, theta_dot, model)
    return backstepping_torque(eta, eta_dot, M, gains.stiffness, gains.epsilon,
                               gains.A1, gains.A2, gains.cancel, gains.cross)


@njit(cache=True)
def _scheduled(theta, theta_dot, eta, eta_dot, gains, model):
    return scheduled_feedback(theta[1], eta, eta_dot, gains.grid, gains.gains)


register(NoGains, _none)
register(BacksteppingGains, _backstepping)
register(LqrSchedule, _scheduled)


def _law(theta, theta_dot, eta, eta_dot, gains, model):
    """Stands for the law of a gain record inside compiled code (see :func:`fast_torque`)."""
    raise NotImplementedError("compiled code only")


@overload(_law)
def _law_of(theta, theta_dot, eta, eta_dot, gains, model):
    """Pick the registered law by the type of its gain record, when numba compiles the caller."""
    kernel = KERNELS.get(getattr(gains, "instance_class", None))
    if kernel is None:
        return None
    return lambda theta, theta_dot, eta, eta_dot, gains, model: kernel(
        theta, theta_dot, eta, eta_dot, gains, model)


@njit(cache=True)
def fast_torque(theta, theta_dot, eta, eta_dot, gains, model):
    """τf (N m) from the boundary-layer state η = δ − δ̄, η̇ (m, m/s) by the law registered for
    the type of the gain record ``gains`` (NoGains: none; BacksteppingGains: the paper's law at
    M(θ2, δ = 0); LqrSchedule: the scheduled LQR), compiled once per record type and cached."""
    return _law(theta, theta_dot, eta, eta_dot, gains, model)
