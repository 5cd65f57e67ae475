"""Names a module gives on first use (a module-level ``__getattr__``), so a process imports
only what it runs: a package's names from their submodules, and numba kernels compiled (or
loaded from the cache) when first named, not when their module is imported."""
from __future__ import annotations

import importlib
import sys
from typing import Callable


def attributes(module: str, make: dict[str, Callable[[], object]]):
    """A ``__getattr__`` for ``module`` that builds name ``n`` with ``make[n]()`` on first use
    and keeps it in the module (later lookups do not come here)."""
    def __getattr__(name):
        if name not in make:
            raise AttributeError(f"module {module!r} has no attribute {name!r}")
        value = make[name]()
        setattr(sys.modules[module], name, value)
        return value
    return __getattr__


def from_submodules(package: str, homes: dict[str, str]):
    """``__getattr__`` of a package whose name ``n`` lives in submodule ``homes[n]``."""
    return attributes(package, {
        name: (lambda name=name, home=home:
               getattr(importlib.import_module(f"{package}.{home}"), name))
        for name, home in homes.items()})


def compiled(module: str, kernels: dict[str, Callable]):
    """``__getattr__`` giving ``kernels[n]`` compiled by numba (cache=True) as name ``n``."""
    def jit(function):
        from numba import njit

        return njit(cache=True)(function)
    return attributes(module, {name: (lambda f=f: jit(f)) for name, f in kernels.items()})
