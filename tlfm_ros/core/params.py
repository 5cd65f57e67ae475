"""Load and validate the one parameter file that every tool and node reads.

The file is in ROS 2 ``ros__parameters`` format (``/**: ros__parameters: {...}``) so that
``--ros-args --params-file config/tlfm.yaml`` gives the nodes exactly what the offline tools
read. Every leaf is checked against :data:`SCHEMA`; an error names the file and the dotted key.
"""
from __future__ import annotations

import copy
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np
import yaml

from tlfm_ros.hil.keys import QUANSER_KEYS, board_lines_problem
from tlfm_ros.control import law   # the law API: no tlfm_ros import of its own

PACKAGE = "tlfm_ros"
DEFAULT_CONFIG = "tlfm.yaml"


class ConfigError(ValueError):
    """A parameter file or value that cannot be used; the message names the key."""


# --- leaf checks -----------------------------------------------------------------------------

def _number(lo=-math.inf, hi=math.inf, lo_open=False, integer=False, hi_open=False):
    def check(key, v):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f"{key}: expected a number, got {v!r}")
        if integer and int(v) != v:
            raise ConfigError(f"{key}: expected a whole number, got {v!r}")
        v = int(v) if integer else float(v)
        if (not math.isfinite(v) or v < lo or v > hi or (lo_open and v == lo)
                or (hi_open and v == hi)):
            left, right = "(" if lo_open else "[", ")" if hi_open else "]"
            raise ConfigError(f"{key}: {v!r} is outside the allowed range {left}{lo}, {hi}{right}")
        return v
    check.bounds = (lo, hi, lo_open, hi_open)
    check.integer = integer
    return check


def _vector(n, **limits):
    item = _number(**limits)

    def check(key, v):
        if not isinstance(v, (list, tuple)) or len(v) != n:
            raise ConfigError(f"{key}: expected a list of {n} numbers, got {v!r}")
        return tuple(item(f"{key}[{i}]", x) for i, x in enumerate(v))
    check.bounds, check.integer, check.length = item.bounds, item.integer, n
    return check


def _names(n):
    def check(key, v):
        if (not isinstance(v, (list, tuple)) or len(v) != n or len(set(v)) != n
                or not all(isinstance(x, str) and x for x in v)):
            raise ConfigError(f"{key}: expected {n} different non-empty names, got {v!r}")
        return tuple(v)
    check.constraints = f"{n} different non-empty names"
    return check


def _choice(*options):
    def check(key, v):
        if v not in options:
            raise ConfigError(f"{key}: {v!r} is not one of {', '.join(options)}")
        return v
    check.constraints = f"one of {', '.join(options)}"
    return check


def _bool(key, v):
    """A true YAML boolean (``true``/``false``); 0/1 and strings are rejected."""
    if not isinstance(v, bool):
        raise ConfigError(f"{key}: expected true or false, got {v!r}")
    return v


_bool.constraints = "true or false"


POSITIVE = _number(0.0, lo_open=True)
NONNEG = _number(0.0)
number, vector, names, choice, boolean = _number, _vector, _names, _choice, _bool  # a law's Param


_LINK = {
    "mass": POSITIVE,
    "length": POSITIVE,
    "flexural_rigidity": POSITIVE,
    "modal_damping_ratio": _number(0.0, 1.0),
}

#: dotted key -> check; the check returns the normalised value or raises ConfigError.
SCHEMA: dict[str, Callable[[str, Any], Any]] = {
    "joints": _names(2),
    "arm.n_modes": _number(1, 4, integer=True),
    **{f"arm.link_1.{k}": c for k, c in _LINK.items()},
    **{f"arm.link_2.{k}": c for k, c in _LINK.items()},
    "arm.hub_1_inertia": POSITIVE,
    "arm.hub_2_mass": NONNEG,
    "arm.hub_2_inertia": NONNEG,
    "arm.rotor_2_inertia": NONNEG,
    "arm.payload_mass": NONNEG,
    "arm.payload_inertia": NONNEG,
    "arm.joint_damping": _vector(2, lo=0.0),
    "arm.joint_friction": _vector(2, lo=0.0),
    # Modelling choices the paper leaves open (tlfm_ros/model/assumptions.py, docs/model.md).
    "arm.rotor_2_placement": _choice("motor_shaft", "link_2"),
    "arm.rotor_2_coupling": _choice("same", "opposite", "none"),
    "arm.flexural_rigidity_source": _choice("given", "kstiff", "geometric"),
    "arm.link_inertia_source": _choice("strip", "table"),
    "arm.joint_stops.enabled": _bool,
    "arm.joint_stops.angle": _vector(2, lo=0.0, hi=math.pi, lo_open=True),
    "motor.resistance": _vector(2, lo=0.0, lo_open=True),
    "motor.torque_constant": _vector(2, lo=0.0, lo_open=True),
    "motor.back_emf_constant": _vector(2, lo=0.0),
    "motor.gear_ratio": _vector(2, lo=0.0, lo_open=True),
    "motor.gear_efficiency": _vector(2, lo=0.0, hi=1.0, lo_open=True),
    "motor.motor_efficiency": _vector(2, lo=0.0, hi=1.0, lo_open=True),
    "motor.voltage_limit": _vector(2, lo=0.0, lo_open=True),
    "loop.rate": _number(1.0, 100000.0),
    "loop.plant_substeps": _number(1, 1000, integer=True),
    "loop.mode": _choice("lockstep", "realtime"),
    "loop.lockstep_timeout": _number(0.0, 3600.0, lo_open=True),
    "loop.command_timeout": _number(0.0, 3600.0, lo_open=True),
    "loop.reference_preview": _number(1, 100000, integer=True),
    "loop.fresh_warn": _number(0.0, 1.0),
    # The offline loop's command channel (tlfm_ros/offline/channel.py): delay in periods, lost fraction.
    "loop.command_delay": _number(0, 1000, integer=True),
    "loop.command_loss": _number(0.0, 1.0, hi_open=True),
    "loop.command_loss_seed": _number(0, 2 ** 32 - 1, integer=True),
    "initial.theta": _vector(2, lo=-math.pi, hi=math.pi),
    "initial.theta_dot": _vector(2),
    "reference.preset": _choice("paper", "chaotic", "custom"),
    "reference.coefficients": _vector(3),
    "reference.initial_state": _vector(3),
    "reference.scale": _vector(2),
    "reference.offset": _vector(2),
    # The control laws' own keys (controller.<law>.*) come from the laws (tlfm_ros/control/law.py).
    "controller.name": law.name_check(("preset", "slow", "whole"), ConfigError),
    "controller.slow_law": law.name_check(("slow",), ConfigError),
    "controller.fast_law": law.name_check(("fast",), ConfigError),
    "safety.enabled": _bool,
    "safety.deflection_limit": _vector(2, lo=0.0, lo_open=True),
    "safety.joint_limit": _vector(2, lo=0.0, lo_open=True),
    "scenario.name": _choice("paper", "impulse"),
    "scenario.impulse_torque": _vector(2),
    "scenario.impulse_start": NONNEG,
    "scenario.impulse_duration": NONNEG,
    # Rig I/O (model/sensors.py), the modal observer (control/observer.py): off in tlfm.yaml.
    "sensors.encoder.enabled": _bool,
    "sensors.encoder.counts_per_rev": _vector(2, lo=1, hi=2 ** 31, integer=True),
    "sensors.velocity_filter.enabled": _bool,
    "sensors.velocity_filter.cutoff_hz": _number(0.0, 1.0e5, lo_open=True),
    "sensors.velocity_filter.damping": _number(0.0, 10.0, lo_open=True),
    "sensors.strain_gauge.enabled": _bool,
    "sensors.strain_gauge.thickness": _vector(2, lo=0.0, hi=0.1, lo_open=True),
    "sensors.strain_gauge.noise": _vector(2, lo=0.0, hi=1.0),
    "sensors.strain_gauge.bias": _vector(2, lo=-1.0, hi=1.0),
    "sensors.strain_gauge.bias_removal_time": _number(0.0, 60.0),
    "sensors.strain_gauge.seed": _number(0, 2 ** 32 - 1, integer=True),
    "sensors.strain_gauge.bias_removal_online": _vector(2, lo=0.0, hi=60.0),
    "sensors.strain_gauge.lowpass_hz": _number(0.0, 1.0e5),
    "amplifier.mode": _choice("voltage", "current"),
    "amplifier.current_limit": _vector(2, lo=0.0, lo_open=True),
    "observer.enabled": _bool,
    "observer.process_noise": _vector(2, lo=0.0, lo_open=True),
    "observer.modal_process_noise": _vector(2, lo=0.0),
    "observer.measurement_noise": _vector(4, lo=0.0, lo_open=True),
    "observer.schedule_points": _number(3, 1001, integer=True),
    # The live view (tlfm_ros/nodes/viz.py): off the loop, at its own rate.
    "viz.display_rate": _number(1.0, 60.0),
    "viz.exaggeration": _number(1.0, 1000.0),
    "viz.foxglove_port": _number(0, 65535, integer=True),
    # The Quanser HIL board of the real rig (tlfm_ros/hil/keys.py, config/quanser_hil.yaml).
    **{key: {"choice": _choice, "vector": _vector, "number": _number, "bool": lambda: _bool}[kind](
        *args, **limits) for key, (kind, args, limits) in QUANSER_KEYS.items()},
}


SCHEMA = law.Schema(SCHEMA)   # + every installed law's parameters, found on first use


def flatten(tree: Mapping, prefix: str = "") -> dict[str, Any]:
    """Nested mapping -> {dotted.key: leaf}."""
    out = {}
    for k, v in tree.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def unflatten(flat: Mapping[str, Any]) -> dict:
    """{dotted.key: leaf} -> nested dict (the inverse of :func:`flatten`)."""
    tree: dict = {}
    for key, v in flat.items():
        node = tree
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = v
    return tree


class Params(Mapping):
    """Validated, read-only parameters: ``p["arm.link_1.mass"]`` or ``p.section("arm")``."""

    def __init__(self, flat: Mapping[str, Any], source: str = "<dict>"):
        self._flat = dict(flat)
        self.source = source

    def __getitem__(self, key):
        return self._flat[key]

    def __iter__(self):
        return iter(self._flat)

    def __len__(self):
        return len(self._flat)

    def section(self, name: str) -> dict:
        """The nested dict below ``name`` (e.g. ``"reference"``)."""
        pre = name + "."
        return unflatten({k[len(pre):]: v for k, v in self._flat.items() if k.startswith(pre)})

    def array(self, key: str) -> np.ndarray:
        """A list-valued parameter as a float array."""
        return np.asarray(self._flat[key], dtype=float)

    @property
    def dt(self) -> float:
        """Sample period (s)."""
        return 1.0 / self._flat["loop.rate"]

    def replace(self, **overrides) -> "Params":
        """A validated copy with some keys changed (``arm__n_modes=3`` or {"arm.n_modes": 3})."""
        flat = dict(self._flat)
        flat.update(_dotted(overrides))
        return validate(flat, self.source)

    def to_ros(self) -> dict:
        """The ``ros__parameters`` document for these values (lists stay lists)."""
        tree = unflatten({k: list(v) if isinstance(v, tuple) else v for k, v in self._flat.items()})
        return {"/**": {"ros__parameters": tree}}


def _dotted(overrides: Mapping[str, Any]) -> dict[str, Any]:
    return {k.replace("__", "."): v for k, v in overrides.items()}


def validate(flat: Mapping[str, Any], source: str = "<dict>") -> Params:
    """Check every key of :data:`SCHEMA` is present (or a law's default), valid, none unknown."""
    flat = {**law.defaults(), **flat}
    unknown = sorted(set(flat) - set(SCHEMA))
    if unknown:
        raise ConfigError(f"{source}: unknown parameter {unknown[0]}{did_you_mean(unknown[0])}")
    out = {}
    for key, check in SCHEMA.items():
        if key not in flat:
            raise ConfigError(f"{source}: missing parameter {key}")
        try:
            out[key] = check(key, flat[key])
        except ConfigError as err:
            raise ConfigError(f"{source}: {err}") from None
    if why := board_lines_problem(out) or law.selection_error(out):
        raise ConfigError(f"{source}: {why}")
    return Params(out, source)


def did_you_mean(key: str) -> str:
    """" (did you mean K?)" for the known parameter K nearest to ``key``, else ""."""
    import difflib

    near = difflib.get_close_matches(key, SCHEMA, n=1, cutoff=0.6)
    return f" (did you mean {near[0]}?)" if near else ""


def check_value(key: str, value: Any) -> Any:
    """One parameter's value checked on its own (ConfigError naming the key; an unknown key
    with the nearest known one)."""
    if key not in SCHEMA:
        raise ConfigError(f"unknown parameter {key}{did_you_mean(key)}")
    return SCHEMA[key](key, value)


def ros_parameters(document: Any, source: str) -> dict:
    """The parameter tree of a ``ros__parameters`` document (first node entry)."""
    if not isinstance(document, Mapping) or not document:
        raise ConfigError(f"{source}: expected a ros__parameters document")
    entry = next(iter(document.values()))
    if not isinstance(entry, Mapping) or "ros__parameters" not in entry:
        raise ConfigError(f"{source}: expected '<node>: ros__parameters:' at the top")
    tree = entry["ros__parameters"] or {}
    if not isinstance(tree, Mapping):
        raise ConfigError(f"{source}: ros__parameters must be a mapping, got {tree!r}")
    return tree


def config_dir() -> Path:
    """Where the shipped config/*.yaml live: the source tree, or share/tlfm_ros/config."""
    here = Path(__file__).resolve().parents[2] / "config"
    candidates = [here, Path(sys.prefix) / "share" / PACKAGE / "config"]
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            candidates.append(Path(prefix) / "share" / PACKAGE / "config")
    for c in candidates:
        if (c / DEFAULT_CONFIG).is_file():
            return c
    raise ConfigError(f"no {DEFAULT_CONFIG} found in: " + ", ".join(map(str, candidates)))


def resolve(path: str | os.PathLike | None) -> Path:
    """A config path, or a shipped config's name (``geometric`` -> config/geometric.yaml)."""
    if path is None:
        return config_dir() / DEFAULT_CONFIG
    p = Path(path)
    if p.is_file():
        return p
    if not p.suffix and p.parent == Path("."):
        shipped = config_dir() / f"{p.name}.yaml"
        if shipped.is_file():
            return shipped
    names = ", ".join(sorted(f.stem for f in config_dir().glob("*.yaml")))
    raise ConfigError(f"{p}: no such config file (a path, or a shipped name: {names})")


def load(path: str | os.PathLike | None = None, **overrides) -> Params:
    """Load, merge over the defaults, and validate a parameter file.

    A file may give only some keys (e.g. a profile that changes the EI); the rest come from
    config/tlfm.yaml. Overrides use ``__`` for dots: ``load(arm__n_modes=3)``.
    """
    base = _read(config_dir() / DEFAULT_CONFIG)
    p = resolve(path)
    flat = dict(base)
    if p.resolve() != (config_dir() / DEFAULT_CONFIG).resolve():
        flat.update(_read(p))
    flat.update(_dotted(overrides))
    return validate(flat, str(p))


def from_tree(tree: Mapping, source: str = "<ros parameters>") -> Params:
    """Validate a nested parameter tree (what a node reads from its ROS parameters)."""
    base = _read(config_dir() / DEFAULT_CONFIG)
    base.update(flatten(tree))
    return validate(base, source)


def _read(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text()
    except OSError as err:
        raise ConfigError(f"{path}: cannot read ({err.strerror})") from None
    # libyaml's parser where PyYAML has one (≈6× faster; the same constructor, so the same
    # values); on an error, PyYAML's own parser gives its verdict and message (the line's text)
    try:
        doc = yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    except yaml.YAMLError:
        try:
            doc = yaml.safe_load(text)
        except yaml.YAMLError as err:
            raise ConfigError(f"{path}: not valid YAML ({' '.join(str(err).split())})") from None
    return flatten(copy.deepcopy(ros_parameters(doc, str(path))))


@dataclass(frozen=True)
class LinkSpec:
    """One link's physical data, gathered for the model."""

    mass: float
    length: float
    EI: float
    zeta: float

    @property
    def rho(self) -> float:
        """Linear density (kg/m): uniform strip, M/L."""
        return self.mass / self.length


def links(p: Params) -> tuple[LinkSpec, LinkSpec]:
    """The two links' specs."""
    return tuple(
        LinkSpec(p[f"arm.link_{i}.mass"], p[f"arm.link_{i}.length"],
                 p[f"arm.link_{i}.flexural_rigidity"], p[f"arm.link_{i}.modal_damping_ratio"])
        for i in (1, 2))
