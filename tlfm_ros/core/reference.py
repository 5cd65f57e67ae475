"""Genesio–Tesi reference trajectory for the two joints, and tools to classify its dynamics.

The paper (eq. (45)) generates the desired joint trajectory from the jerk system

    y1' = y2,   y2' = y3,   y3' = p3 y3 + p2 y2 + p1 y1 + y1²

integrated with fixed-step RK4 at h = 1 ms, and uses yd = y1, ẏd = y2, ÿd = y3.
:class:`GenesioTesi` reproduces that generator bit for bit, so that a lockstep ROS node
and the offline simulator see the same reference. Whether a coefficient set is chaotic:
:mod:`tlfm_ros.core.chaos`.
"""
import math

import numpy as np

from tlfm_ros.core import lazy

__all__ = ["PRESETS", "genesio_tesi", "GenesioTesi", "from_params", "for_loop"]

PRESETS = {
    # Paper, eq. (45) and text below it: p1 = -1.1, p2 = -1.2, p3 = -0.50. From
    # y(0) = [0.1, 0.1, 0.002] this is a stable period-4 limit cycle (period 23.1 s), not
    # chaos (see classify() and test/unit/core/test_reference.py). The attraction is weak (Floquet
    # multiplier ≈ 0.955 per period, time constant ≈ 500 s), so a run of tens of seconds
    # sees the transient, which is wider than the cycle.
    "paper": (-1.1, -1.2, -0.5),
    # Genesio & Tesi, Automatica 28(3), 1992: y3' = -c y1 - b y2 - a y3 + y1² with
    # (a, b, c) = (0.44, 1.1, 1), i.e. p = (-c, -b, -a). Chaotic, largest exponent ≈ 0.1 1/s.
    "chaotic": (-1.0, -1.1, -0.44),
}
"""Named coefficient sets ``(p1, p2, p3)`` of the Genesio–Tesi system."""



def genesio_tesi(y, p):
    """Genesio–Tesi vector field, eq. (45).

    Parameters
    ----------
    y : array_like, shape (3,) or (3, n)
        State (y1, y2, y3) = (position rad, velocity rad/s, acceleration rad/s²).
    p : array_like, shape (3,)
        Coefficients (p1, p2, p3).

    Returns
    -------
    ydot : ndarray, same shape as `y`
        Time derivative (y2, y3, p3 y3 + p2 y2 + p1 y1 + y1²).
    """
    y1, y2, y3 = np.asarray(y, dtype=float)
    p1, p2, p3 = p
    return np.array([y2, y3, p3 * y3 + p2 * y2 + p1 * y1 + y1 * y1])


def _rk4_step(y1, y2, y3, p1, p2, p3, h):
    """One classic RK4 step of eq. (45) on Python floats (the reference implementation)."""
    a1, a2, a3 = y2, y3, p3 * y3 + p2 * y2 + p1 * y1 + y1 * y1
    u1, u2, u3 = y1 + 0.5 * h * a1, y2 + 0.5 * h * a2, y3 + 0.5 * h * a3
    b1, b2, b3 = u2, u3, p3 * u3 + p2 * u2 + p1 * u1 + u1 * u1
    u1, u2, u3 = y1 + 0.5 * h * b1, y2 + 0.5 * h * b2, y3 + 0.5 * h * b3
    c1, c2, c3 = u2, u3, p3 * u3 + p2 * u2 + p1 * u1 + u1 * u1
    u1, u2, u3 = y1 + h * c1, y2 + h * c2, y3 + h * c3
    d1, d2, d3 = u2, u3, p3 * u3 + p2 * u2 + p1 * u1 + u1 * u1
    return (y1 + h / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1),
            y2 + h / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + d2),
            y3 + h / 6.0 * (a3 + 2.0 * b3 + 2.0 * c3 + d3))


def finite_vector(value, n, name):
    """Return `value` as a tuple of `n` finite floats, or raise ValueError naming `name`."""
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        out = ()
    if len(out) != n or not all(math.isfinite(v) for v in out):
        raise ValueError(f"{name}: expected {n} finite numbers, got {value!r}")
    return out


def positive_number(value, name):
    """Return `value` as a finite float > 0, or raise ValueError naming `name`."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        out = math.nan
    if not (math.isfinite(out) and out > 0.0):
        raise ValueError(f"{name}: expected a finite number > 0, got {value!r}")
    return out


class GenesioTesi:
    """Genesio–Tesi reference generator for joints 1 and 2, fixed-step RK4.

    Both joints follow y1 with their own scale and offset:
    yd_j = offset_j + scale_j y1, ẏd_j = scale_j y2, ÿd_j = scale_j y3.

    Parameters
    ----------
    coefficients : sequence of 3 float
        (p1, p2, p3) of eq. (45); the default is the paper's set.
    initial_state : sequence of 3 float
        y(0) = (y1, y2, y3) (rad, rad/s, rad/s²).
    dt : float
        RK4 step (s).
    scale : sequence of 2 float
        Per-joint gain on y (dimensionless).
    offset : sequence of 2 float
        Per-joint offset added to the position (rad).

    Attributes
    ----------
    k : int
        Number of steps taken since reset (time k·dt).
    """

    def __init__(self, coefficients=PRESETS["paper"], initial_state=(0.1, 0.1, 0.002),
                 dt=1e-3, scale=(1.0, 1.0), offset=(0.0, 0.0)):
        self.coefficients = finite_vector(coefficients, 3, "coefficients")
        self.initial_state = finite_vector(initial_state, 3, "initial_state")
        self.dt = positive_number(dt, "dt")
        self.scale = np.array(finite_vector(scale, 2, "scale"))
        self.offset = np.array(finite_vector(offset, 2, "offset"))
        self.reset()

    def reset(self):
        """Return to y(0) and k = 0."""
        self._y = self.initial_state
        self.k = 0

    def step(self):
        """Advance the state by one RK4 step of dt."""
        self._y = _rk4_step(*self._y, *self.coefficients, self.dt)
        self.k += 1

    @property
    def state(self):
        """Current state y = (y1, y2, y3) (rad, rad/s, rad/s²), shape (3,)."""
        return np.array(self._y)

    def sample(self):
        """Desired joint trajectory at the current step.

        Returns
        -------
        yd, yd_dot, yd_ddot : ndarray, shape (2,)
            Position (rad), velocity (rad/s) and acceleration (rad/s²) for joints 1, 2.
        """
        y1, y2, y3 = self._y
        return self.offset + self.scale * y1, self.scale * y2, self.scale * y3

    def at_step(self, k):
        """Sample after exactly `k` steps from reset, leaving the generator at step `k`.

        Steps forward from the current state when ``k >= self.k``, otherwise resets and
        replays, so the result is bit-identical to `k` calls of :meth:`step` after reset.

        Parameters
        ----------
        k : int
            Step index (time k·dt), k >= 0.

        Returns
        -------
        yd, yd_dot, yd_ddot : ndarray, shape (2,)
            As :meth:`sample`.
        """
        if int(k) != k or k < 0:
            raise ValueError(f"k: expected an integer >= 0, got {k!r}")
        k = int(k)
        if k < self.k:
            self.reset()
        while self.k < k:
            self.step()
        return self.sample()

    def window(self, k0, n):
        """The samples of steps k0 … k0 + n − 1 as arrays (n, 2): yd, ẏd, ÿd.

        Each row is exactly :meth:`at_step` of its step (the preview the reference node
        publishes); leaves the generator at step k0 + n − 1.
        """
        rows = [self.at_step(k) for k in range(k0, k0 + n)]
        return tuple(np.array([r[i] for r in rows]) for i in range(3))

    def trajectory(self, n_steps):
        """States from reset over `n_steps` steps, without touching the generator state.

        Parameters
        ----------
        n_steps : int
            Number of RK4 steps.

        Returns
        -------
        t : ndarray, shape (n_steps + 1,)
            Times k·dt (s).
        y : ndarray, shape (n_steps + 1, 3)
            States (rad, rad/s, rad/s²), identical to those :meth:`step` produces.
        """
        y = np.empty((n_steps + 1, 3))
        state = self.initial_state
        y[0] = state
        for i in range(1, n_steps + 1):
            state = _rk4_step(*state, *self.coefficients, self.dt)
            y[i] = state
        return np.arange(n_steps + 1) * self.dt, y


_PARAM_KEYS = ("preset", "coefficients", "initial_state", "scale", "offset")


def for_loop(params):
    """The configured generator (a :class:`tlfm_ros.core.params.Params`) at the loop period."""
    return from_params(params.section("reference"), params.dt)


def from_params(section, dt):
    """Build a :class:`GenesioTesi` from the ``reference`` section of a configuration.

    Parameters
    ----------
    section : mapping
        Keys ``preset`` ('paper' | 'chaotic' | 'custom'), ``coefficients`` [3] (required
        for 'custom'; for a named preset it may be absent, and if given must equal the
        preset), ``initial_state`` [3], ``scale`` [2], ``offset`` [2]. Missing keys other
        than ``coefficients`` take the :class:`GenesioTesi` defaults, preset 'paper'.
    dt : float
        RK4 step (s).

    Returns
    -------
    GenesioTesi

    Raises
    ------
    ValueError
        Unknown key or preset, wrong length, non-finite value; the message names the key.
    """
    unknown = sorted(set(section) - set(_PARAM_KEYS))
    if unknown:
        raise ValueError(f"reference.{unknown[0]}: unknown key (expected one of "
                         f"{', '.join(_PARAM_KEYS)})")
    preset = section.get("preset", "paper")
    if preset != "custom" and preset not in PRESETS:
        raise ValueError(f"reference.preset: expected one of "
                         f"{', '.join(list(PRESETS) + ['custom'])}, got {preset!r}")
    coefficients = section.get("coefficients")
    if coefficients is not None:
        coefficients = finite_vector(coefficients, 3, "reference.coefficients")
    if preset == "custom":
        if coefficients is None:
            raise ValueError("reference.coefficients: required when reference.preset is "
                             "'custom'")
    elif coefficients is None:
        coefficients = PRESETS[preset]
    elif coefficients != PRESETS[preset]:
        raise ValueError(f"reference.coefficients: {list(coefficients)} contradicts "
                         f"reference.preset {preset!r} = {list(PRESETS[preset])}; "
                         f"use preset 'custom'")
    return GenesioTesi(
        coefficients=coefficients,
        initial_state=finite_vector(section.get("initial_state", (0.1, 0.1, 0.002)), 3,
                                     "reference.initial_state"),
        dt=positive_number(dt, "dt"),
        scale=finite_vector(section.get("scale", (1.0, 1.0)), 2, "reference.scale"),
        offset=finite_vector(section.get("offset", (0.0, 0.0)), 2, "reference.offset"),
    )


#: ``rk4_step_compiled``: :func:`_rk4_step` compiled by numba (for the compiled loops), made on
#: first use, so the reference node, which steps in Python, never imports numba
__getattr__ = lazy.compiled(__name__, {"rk4_step_compiled": _rk4_step})
