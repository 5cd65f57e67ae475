"""Plant physics: clamped-mass modes, the arm's dynamics, and the motors.

The names below are loaded on first use (module ``__getattr__``), so a process that needs
only the motor or the sensors (the mixer) does not import the dynamics, scipy.optimize and
numba with the package.
"""
__all__ = ["TLFM", "ClampedMassModes", "clamped_mass_modes", "Motor"]

_HOME = {"TLFM": "dynamics", "ClampedMassModes": "modes", "clamped_mass_modes": "modes",
         "Motor": "motor"}


def __getattr__(name):
    if name in _HOME:
        import importlib

        value = getattr(importlib.import_module(f"{__name__}.{_HOME[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
