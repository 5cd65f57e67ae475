"""Quanser's decoupled LQR of the 2 DOF Serial Flexible Link, in pure numpy/scipy.

Quanser designs one LQR per stage on a linear two-inertia model (docs/sources.md [2], [13];
docs/control.md "Quanser's LQR"): stage i has the state x = [θ_i1 joint angle, θ_i2 deflection
angle, their rates] and the input u = motor current (A),

    J1 θ̈1 = Ks α + B2 α̇ − B1 θ̇1 + Ktg u,    α̈ = −(J1 + J2)/(J1 J2) (Ks α + B2 α̇) + (B1 θ̇1 − Ktg u)/J1,

(J1 the drive's inertia, J2 the loaded link's, Ks the link's lumped stiffness 3EI/L, B1 the
drive's and B2 the link's viscous damping, Ktg the torque per ampere at the load). The gains
K = R⁻¹ Bᵀ P (continuous Riccati equation) with Quanser's weights, and u = −K (x − x_ref),
x_ref = [reference, 0, 0, 0]. ``psf`` (partial-state feedback) zeroes the deflection gains.

The controller's constants are Quanser's design numbers, not the emulated plant's: the
controller is fixed while the plant profile varies (that is what validation tests).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tlfm_ros.core import params as P
from tlfm_ros.control.law import Law, LawInput, Param
from tlfm_ros.model.motor import torque_per_ampere
from tlfm_ros.model.sensors import VelocityFilter

#: Quanser's stage constants (docs/sources.md [2]): J1 = Kg² Jm + J_fixture, J2 the loaded
#: link's inertia, Ks = E w t³ / (4 L), B1 at the drive output, B2 the link's, Ktg = 0.75 Kt Kg
STAGES = (
    {"J1": 100.0 ** 2 * 6.28e-6 + 7.3616e-4, "J2": 0.18028257 - 1.578 * 0.079 ** 2,
     "Ks": 2.068427e11 * 0.0762 * 0.00127 ** 3 / (4 * 0.202), "B1": 4.0, "B2": 0.0,
     "Ktg": 0.75 * 0.119 * 100.0},
    {"J1": 50.0 ** 2 * 1.03e-6 + 4.4455e-4,
     "J2": 0.157 * (0.0445 ** 2 + 0.0224 ** 2) / 12 + 0.157 * 0.202 ** 2,
     "Ks": 2.068427e11 * 0.0381 * 0.000889 ** 3 / (4 * 0.20185), "B1": 1.5, "B2": 0.085608,
     "Ktg": 0.75 * 0.0232 * 50.0},
)
#: Quanser's weights: Q = diag(q), R = r, per stage
WEIGHTS = (((2500.0, 1.0, 1.0, 100.0), 10.0), ((2500.0, 1.0, 1.0, 50.0), 10.0))
VARIANTS = ("fsf", "psf")


def stage_model(J1, J2, Ks, B1, B2, Ktg):
    """(A, B) of one stage, x = [θ, α, θ̇, α̇] (rad, rad/s), u in A (module docstring)."""
    s = (J1 + J2) / (J1 * J2)
    A = np.array([[0.0, 0.0, 1.0, 0.0],
                  [0.0, 0.0, 0.0, 1.0],
                  [0.0, Ks / J1, -B1 / J1, B2 / J1],
                  [0.0, -s * Ks, B1 / J1, -s * B2]])
    B = np.array([[0.0], [0.0], [Ktg / J1], [-Ktg / J1]])
    return A, B


def lqr_gain(A, B, q, r) -> np.ndarray:
    """K (4,) of u = −K x minimising ∫ xᵀ diag(q) x + r u² dt."""
    # scipy.linalg here, not at the top: the law registry imports this module in every process
    from scipy.linalg import solve_continuous_are

    R = np.atleast_2d(float(r))
    P = solve_continuous_are(A, B, np.diag(q), R)
    return np.linalg.solve(R, B.T @ P).ravel()


def gains(variant: str = "fsf") -> np.ndarray:
    """(2, 4) gains of both stages (A/rad, A s/rad); psf: the deflection gains zero."""
    if variant not in VARIANTS:
        raise ValueError(f"Quanser LQR variant {variant!r} is not one of {', '.join(VARIANTS)}")
    K = np.array([lqr_gain(*stage_model(**st), q, r) for st, (q, r) in zip(STAGES, WEIGHTS)])
    if variant == "psf":
        K[:, [1, 3]] = 0.0
    return K


@dataclass
class QuanserLqr:
    """The controller as it runs on the rig, one sample at a time.

    Inputs per sample: joint angles θ (rad, encoders), joint rates θ̇ (rad/s, the rig's 40 Hz
    filter), the deflection angles α (rad, through the gauge chain), the reference (rad). The
    deflection rates come from the same 40 Hz ζ 0.9 differentiator applied to α (internal
    state). Output: the motor currents (A), before the amplifier's limit.
    """

    K: np.ndarray
    dt: float
    rate_hz: float = 40.0
    rate_damping: float = 0.9

    def __post_init__(self):
        self.K = np.asarray(self.K, float)
        self.alpha_rate = VelocityFilter(self.rate_hz, self.rate_damping, self.dt)

    def reset(self) -> None:
        """At rest (the deflection-rate filter's history cleared)."""
        self.alpha_rate.reset()

    def current(self, theta, theta_dot, alpha, reference) -> np.ndarray:
        """u = −K (x − x_ref) per stage (A)."""
        alpha = np.asarray(alpha, float)
        alpha_dot = self.alpha_rate(alpha)
        K = self.K
        e = np.asarray(theta, float) - np.asarray(reference, float)
        return -(K[:, 0] * e + K[:, 1] * alpha + K[:, 2] * np.asarray(theta_dot, float)
                 + K[:, 3] * alpha_dot)


class QuanserLaw(Law):
    """Quanser's LQR on the control-law API (kind "whole"): the currents of
    :class:`QuanserLqr` from the law input's θ, θ̇ (the rig's rate filter), α (the gauge
    chain) and yd, returned as torques Ktg·u at the load (N m; Ktg = ηg ηm Kt Kg of the
    profile, so the current amplifier's I = τ / Ktg is u again). Subclasses name the variant
    (laws/quanser_fsf.py, laws/quanser_psf.py). State: the α-rate filter's history."""

    kind = "whole"
    needs = frozenset({"alpha"})   # the gauges' α; no modal state, no command
    variant: str = "fsf"
    parameters = {
        "rate_cutoff_hz": Param(P.number(0.0, 1.0e5, lo_open=True), 40.0,
                                "Hz, the filtered differentiator giving the deflection rates"),
        "rate_damping": Param(P.number(0.0, 10.0, lo_open=True), 0.9,
                              "damping ratio of that differentiator"),
    }

    def __init__(self, params, arm):
        super().__init__(params, arm)
        self.ktg = torque_per_ampere(params)
        self.core = QuanserLqr(gains(self.variant), params.dt, self.param("rate_cutoff_hz"),
                               self.param("rate_damping"))

    def reset(self) -> None:
        self.core.reset()

    def __call__(self, x: LawInput) -> np.ndarray:
        return self.ktg * self.core.current(x.theta, x.theta_dot, x.alpha, x.yd)
