"""Modal-state observer for the fast controller: a steady-gain extended Kalman filter.

The fast (vibration) law needs δ, δ̇, which the rig does not measure. It has the encoder
angles θ and the two root strain gauges, read as Quanser's tip displacement
Y_i = κ_i L_i²/3 = (L_i²/3) φ_i''(0)ᵀ δ_i (tlfm_ros/model/sensors.py). So the measurement
model is linear in the state x = (q, q̇):

    y = C x = [θ1; θ2; (L1²/3) φ1''(0)ᵀ δ1; (L2²/3) φ2''(0)ᵀ δ2]

(with ``sensors.strain_gauge.enabled`` false the tip rows are the true tip φ_i(ℓ_i)ᵀδ_i, which
is what the sensors then report).

Prediction, each sample: the full nonlinear plant step (kernels.rk4 with the motor's gain and
back-EMF, the voltage that was applied over the period, the plant's sub-steps) from the last
estimate. Correction: x̂ = x⁻ + L(θ2) (y − C x⁻), with L the steady-state Kalman gain of the
model linearised at rest about θ2 (M depends on θ2 only; the linearisation is exact at rest):

    ẋ = A x + B_u V + B_w w,  A = [[0, I], [−M⁻¹K, −M⁻¹(D + diag(emf, 0))]],
    B_u = [0; M⁻¹ [diag(gain); 0]],  B_w = [0; M⁻¹],

discretised exactly (matrix exponential) at the sample period. The process noise w is a
generalised force held over each sample: on the joints an unknown torque with std
``observer.process_noise`` (N m) (what the impulse scenario is, and what back-EMF and
friction errors look like), on the modal coordinates of link i a force with std
``observer.modal_process_noise[i]`` (N) for the model's own errors (EI, mode shapes: with
0.01 N a ±10 % EI error in the observer's model keeps the loop within ≈6 mrad, against
≈16–20 mrad without it, at almost no cost with the exact model). R = diag of
``observer.measurement_noise`` squared [rad, rad, m, m]. The prior covariance solves the
discrete Riccati equation (scipy), L = P Cᵀ (C P Cᵀ + R)⁻¹; the gains are precomputed on a
uniform θ2 grid over [−π, π] (``observer.schedule_points``) and interpolated linearly at the
measured θ2, as tlfm_ros/control/fast.py schedules the LQR.
"""
from __future__ import annotations

import numpy as np

from tlfm_ros.model import kernels
from tlfm_ros.model.dynamics import TLFM
from tlfm_ros.model.motor import Motor
from tlfm_ros.model.plant import linearised_at_rest
from tlfm_ros.core.params import Params


def measurement_matrix(arm: TLFM, strain_gauges: bool = True) -> np.ndarray:
    """C (4, 2N): θ1, θ2 and the two tip readings, as functions of x = (q, q̇)."""
    n, N = arm.n, arm.N
    C = np.zeros((4, 2 * N))
    C[0, 0] = C[1, 1] = 1.0
    for i, lk in enumerate(arm.links):
        row = lk.length ** 2 / 3.0 * arm.root_curvature[i] if strain_gauges else arm.tip_shape[i]
        C[2 + i, 2 + i * n:2 + (i + 1) * n] = row
    return C


def linearised(arm: TLFM, motor: Motor, theta2: float):
    """Continuous (A, B_u, B_w) of the arm and motors at rest, θ2 given (see the module)."""
    A, Minv = linearised_at_rest(arm, motor, theta2)
    Bw = np.vstack([np.zeros((arm.N, arm.N)), Minv])  # generalised forces: joint torques first
    return A, Bw[:, :2] * motor.gain, Bw


def discretise(A, B, dt):
    """(Φ, Γ) = (e^{A dt}, ∫₀^dt e^{As} ds B): exact for an input held over the period."""
    from scipy.linalg import expm   # scipy.linalg: ≈0.3 s to import, only with the observer

    n, m = B.shape
    E = expm(np.block([[A, B], [np.zeros((m, n + m))]]) * dt)
    return E[:n, :n], E[:n, n:]


def observability(A, C, tol: float = 1e-9) -> dict:
    """PBH (Hautus) test of (A, C) mode by mode, for a C that reads positions only.

    For each eigenvalue λ of A (rest-linearised arm: eigenvectors [v; λ v], v the position
    part), ``visibility`` ‖C [v; λv]‖ / ‖v‖ with v in SI units (rad for θ, m for the modal
    coordinates): how much of a unit mode shape reaches the measurements (0 = that mode is
    unobservable). ``rank`` = n minus the number of unobservable modes, i.e. the rank of the
    observable subspace (the sampled pair has the same, no two eigenvalues alias at these
    rates). ``pbh_min`` / ``pbh_worst_eig``: the least visible mode.
    """
    n = A.shape[0]
    N = n // 2
    lam, V = np.linalg.eig(A)
    vis = np.empty(n)
    for k in range(n):
        v = V[:N, k]
        if np.linalg.norm(v) < 1e-12:     # (a pure-rate eigenvector: use it as it is)
            v = V[:, k]
            vis[k] = np.linalg.norm(C @ v) / np.linalg.norm(v)
            continue
        full = np.concatenate([v, lam[k] * v])
        vis[k] = np.linalg.norm(C @ full) / np.linalg.norm(v)
    unobservable = int(np.sum(vis < tol))
    k = int(np.argmin(vis))
    return {"rank": n - unobservable, "n": n, "visibility": vis, "eigenvalues": lam,
            "pbh_min": float(vis[k]), "pbh_worst_eig": complex(lam[k])}


class ModalObserver:
    """Steady-gain EKF of the arm's full state from θ (encoders) and the two tip readings.

    ``reset(x0)``, then each sample ``update(measurement, applied_voltage)`` with the sensors'
    dict (``theta``, ``tip``; ``theta_dot`` is not used: it is a filtered function of θ) and the
    voltage that was held over the period that just ended. The first update after a reset
    only corrects x0 (the voltage is ignored). Returns (δ̂, δ̂̇, θ̂, θ̂̇).
    """

    def __init__(self, params: Params, arm: TLFM | None = None):
        self.arm = arm or TLFM(params)
        self.motor = Motor.from_params(params)
        self.dt = params.dt
        self.N = self.arm.N
        self.C = measurement_matrix(self.arm, params["sensors.strain_gauge.enabled"])
        self.R = np.diag(np.square(params.array("observer.measurement_noise")))
        modal = np.repeat(params.array("observer.modal_process_noise"), self.arm.n)
        self.W = np.diag(np.square(np.concatenate([params.array("observer.process_noise"), modal])))
        self._args = (self.motor.gain, self.motor.emf, self.dt,
                      int(params["loop.plant_substeps"]), self.arm.kernel_model)
        self.grid = np.linspace(-np.pi, np.pi, int(params["observer.schedule_points"]))
        self.gains = np.array([self.design(t)[0] for t in self.grid])   # (G, 2N, 4)
        self.x = self.arm.state()
        self._fresh = True

    # --- design -----------------------------------------------------------------------------
    def discrete_model(self, theta2: float):
        """(Φ, Γ_u, Γ_w) at the sample period, linearised at rest about θ2."""
        A, Bu, Bw = linearised(self.arm, self.motor, theta2)
        Phi, G = discretise(A, np.hstack([Bu, Bw]), self.dt)
        return Phi, G[:, :2], G[:, 2:]

    def design(self, theta2: float):
        """(L, P): the steady-state Kalman gain (2N, 4) and prior covariance at θ2."""
        from scipy.linalg import solve_discrete_are   # only with the observer (as expm)

        Phi, _, Gw = self.discrete_model(theta2)
        Q = Gw @ self.W @ Gw.T
        # Scale to comparable magnitudes for the Riccati solver (positions ~ C, rates ~ 1/dt).
        s = np.sqrt(np.maximum(np.diag(Q), 1e-300))
        Sx = np.diag(s)
        Phs = np.linalg.solve(Sx, Phi @ Sx)
        Qs = np.linalg.solve(Sx, np.linalg.solve(Sx, Q).T).T
        Cs = self.C @ Sx
        Ps = solve_discrete_are(Phs.T, Cs.T, Qs + 1e-12 * np.eye(len(s)), self.R)
        P = Sx @ Ps @ Sx
        P = 0.5 * (P + P.T)
        L = P @ self.C.T @ np.linalg.inv(self.C @ P @ self.C.T + self.R)
        return L, P

    def gain(self, theta2: float) -> np.ndarray:
        """L(θ2), linearly interpolated on the periodic grid."""
        t = (theta2 + np.pi) % (2.0 * np.pi) - np.pi
        step = self.grid[1] - self.grid[0]
        i = min(int((t - self.grid[0]) / step), len(self.grid) - 2)
        w = (t - self.grid[i]) / step
        return (1.0 - w) * self.gains[i] + w * self.gains[i + 1]

    def error_poles(self, theta2: float = 0.0) -> np.ndarray:
        """Estimation-error poles at θ2 as s = ln(z)/dt (1/s), z the eigenvalues of (I − LC)Φ."""
        Phi, _, _ = self.discrete_model(theta2)
        z = np.linalg.eigvals((np.eye(2 * self.N) - self.gain(theta2) @ self.C) @ Phi)
        s = np.log(z.astype(complex)) / self.dt
        return s[np.argsort(-s.real)]

    # --- running ----------------------------------------------------------------------------
    def reset(self, x0) -> None:
        """Start from the estimate x0 = (q, q̇) (e.g. the encoder angles, links at rest)."""
        self.x = np.asarray(x0, float).copy()
        self._fresh = True

    def update(self, measurement, applied_voltage):
        """One sample: predict over the past period with ``applied_voltage``, then correct."""
        if self._fresh:
            self._fresh = False
            x = self.x
        else:
            x = kernels.rk4(self.x, np.asarray(applied_voltage, float), *self._args)
        theta = np.asarray(measurement["theta"], float)
        y = np.concatenate([theta, np.asarray(measurement["tip"], float)])
        self.x = x + self.gain(theta[1]) @ (y - self.C @ x)
        N = self.N
        return self.x[2:N], self.x[N + 2:], self.x[:2], self.x[N:N + 2]

    @property
    def state(self) -> np.ndarray:
        """The present estimate x̂ = (q̂, q̂̇)."""
        return self.x


class ModalEstimate:
    """The modal state (δ, δ̇) the fast law uses, from wherever this profile has it.

    With ``observer.enabled`` (the rig profile): the :class:`ModalObserver` on what the rig
    measures (θ, the tip readings) and the voltage held over the last period, started from the
    first sample's angles with the links at rest. Otherwise the true modal state, which only a
    simulation has. The offline loop and the fast_controller node both call it once per sample.
    """

    def __init__(self, params: Params, arm: TLFM):
        self.arm = arm
        self.observer = ModalObserver(params, arm) if params["observer.enabled"] else None
        self.started = False

    @property
    def measured(self) -> bool:
        """True when the estimate comes from the rig's measurements (the observer)."""
        return self.observer is not None

    def restart(self) -> None:
        """Start the observer again from the next sample (a new run)."""
        self.started = False

    def __call__(self, theta, theta_dot, tip, applied_voltage, true_modal=None):
        """(δ, δ̇) (m, m/s) for one sample; ``true_modal`` is used only without the observer."""
        if self.observer is None:
            return true_modal
        if not self.started:
            self.started = True
            self.observer.reset(self.arm.state(theta, theta_dot))
        delta, delta_dot, _, _ = self.observer.update({"theta": theta, "tip": tip},
                                                      applied_voltage)
        return delta, delta_dot
