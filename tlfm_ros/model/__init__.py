"""Plant physics: clamped-mass modes, the arm's dynamics, and the motors.

The names below are loaded on first use (module ``__getattr__``), so a process that needs
only the motor or the sensors (the mixer) does not import the dynamics and numba with the
package.
"""
__all__ = ["TLFM", "ClampedMassModes", "clamped_mass_modes", "Motor"]

from tlfm_ros.core import lazy

__getattr__ = lazy.from_submodules(__name__, {
    "TLFM": "dynamics", "ClampedMassModes": "modes", "clamped_mass_modes": "modes",
    "Motor": "motor"})
