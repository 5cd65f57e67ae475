"""DC motor and gearbox of each joint, driven by a voltage or a current amplifier.

``amplifier.mode: voltage`` (the paper's model): τ = ηg ηm Kt Kg (V − Kg Km θ̇) / Rm at the
load (N m), V the armature voltage (V) and θ̇ the joint rate (rad/s). Written as
τ = gain·u − emf·θ̇, the form the plant's integrator evaluates at every RK4 stage.

``amplifier.mode: current`` (the rig's AMPAQ): the command u is the amplifier's current (A)
and its current loop cancels the back-EMF, so τ = Ktg·i with Ktg = ηg ηm Kt Kg (N m/A at the
load; Quanser lumps ηg ηm as 0.75): gain = Ktg, emf = 0, and the command limit is
``amplifier.current_limit``. Every function below is the same in both modes.

numba is imported on first use of a kernel (:func:`voltage_command`, :func:`applied_voltage`,
compiled when first named: module ``__getattr__``), not with the module: the mixer, which only
converts torques (:meth:`Motor.command`, numpy, the same IEEE operations), never loads it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tlfm_ros.core import lazy
from tlfm_ros.core.params import Params


def _voltage_command(torque, theta_dot, gain, emf, limit):
    """(V, clipped): the voltage for a torque demand at the joint rate, clipped to ±limit.

    V = (τ + emf θ̇) / gain per joint; a non-finite demand (a diverged controller) gives 0 V;
    ``clipped`` is 1.0 where the limit acted or the demand was not finite, else 0.0.
    """
    v = (torque + emf * theta_dot) / gain
    clipped = np.zeros(v.shape[0])
    for j in range(v.shape[0]):
        if not np.isfinite(v[j]):
            v[j] = 0.0
            clipped[j] = 1.0
        elif abs(v[j]) > limit[j]:
            clipped[j] = 1.0
        v[j] = min(max(v[j], -limit[j]), limit[j])
    return v, clipped


def _applied_voltage(voltage, theta_dot, gain, emf, rail, torque_limit):
    """(V, limited): what the amplifier puts across each armature for a command (V) at the
    joint's true rate (rad/s), whatever the command: within ±rail (V), and with the load
    torque τ = gain V − emf θ̇ within ±torque_limit (N m; inf in voltage mode); a non-finite
    command gives 0 V. ``limited`` is 1.0 where a limit acted. A command within the limits
    comes out unchanged, bit for bit.
    """
    v = np.empty(voltage.shape[0])
    limited = np.zeros(voltage.shape[0])
    for j in range(voltage.shape[0]):
        u = voltage[j]
        if not np.isfinite(u):
            u = 0.0
            limited[j] = 1.0
        back_emf = emf[j] * theta_dot[j]
        # the current limit's band first, then the rails (which win when the back-EMF alone
        # puts the band beyond them)
        clipped = min(max(u, (back_emf - torque_limit[j]) / gain[j]),
                      (back_emf + torque_limit[j]) / gain[j])
        clipped = min(max(clipped, -rail[j]), rail[j])
        if clipped != u:
            limited[j] = 1.0
        v[j] = clipped
    return v, limited


#: the numba kernels, compiled on first use: public name -> the Python function
__getattr__ = lazy.compiled(__name__, {"voltage_command": _voltage_command,
                                       "applied_voltage": _applied_voltage})


def torque_per_ampere(p: Params) -> np.ndarray:
    """Ktg = ηg ηm Kt Kg per joint (N m/A at the load): the drive's torque per motor ampere."""
    return (p.array("motor.gear_efficiency") * p.array("motor.motor_efficiency")
            * p.array("motor.torque_constant") * p.array("motor.gear_ratio"))


@dataclass(frozen=True)
class Motor:
    """Both joints' drive constants and the amplifier's command limit (module docstring).

    Voltage mode: gain N m/V, emf N m s/rad, ``voltage_limit`` in V. Current mode: gain = Ktg
    N m/A, emf 0, ``voltage_limit`` holds the current limit in A (the command's limit).
    """

    gain: np.ndarray        # N m per command unit: ηg ηm Kt Kg / Rm (V) or ηg ηm Kt Kg (A)
    emf: np.ndarray         # N m s / rad: gain · Kg Km (back-EMF damping at the load), 0 in A
    voltage_limit: np.ndarray  # the command's limit: V, or A in current mode

    @classmethod
    def from_params(cls, p: Params) -> "Motor":
        kg = p.array("motor.gear_ratio")
        ktg = torque_per_ampere(p)
        if p["amplifier.mode"] == "current":
            return cls(ktg, np.zeros(2), p.array("amplifier.current_limit"))
        gain = ktg / p.array("motor.resistance")
        return cls(gain, gain * kg * p.array("motor.back_emf_constant"),
                   p.array("motor.voltage_limit"))

    def torque(self, voltage, theta_dot) -> np.ndarray:
        """Load torque (N m) for armature voltage (V) at joint rate (rad/s)."""
        return self.gain * np.asarray(voltage, float) - self.emf * np.asarray(theta_dot, float)

    def voltage(self, torque, theta_dot) -> np.ndarray:
        """Voltage (V) that produces ``torque`` at ``theta_dot``, before any limit."""
        return (np.asarray(torque, float) + self.emf * np.asarray(theta_dot, float)) / self.gain

    def saturate(self, voltage):
        """Clip to the amplifier range; returns (voltage, per-joint bool: was clipped).

        A non-finite demand (a diverged controller) gives 0 V, flagged as clipped.
        """
        v = np.asarray(voltage, float)
        bad = ~np.isfinite(v)
        clipped = bad | (np.abs(np.where(bad, 0.0, v)) > self.voltage_limit)
        return np.clip(np.where(bad, 0.0, v), -self.voltage_limit, self.voltage_limit), clipped

    def command(self, torque, theta_dot):
        """Voltage for a torque demand at the present rate, clipped: :func:`voltage_command`'s
        operations in numpy (:meth:`voltage` then :meth:`saturate`: the same bits, without
        loading numba).

        Returns (voltage (V), clipped (bool per joint)).
        """
        return self.saturate(self.voltage(torque, theta_dot))
