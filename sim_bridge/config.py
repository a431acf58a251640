"""Parameter files for the simulation: ROS 2 style YAML (``/**: ros__parameters:``) <-> SimConfig.

The dataclass defaults in the modules are the one definition of every number; ``config/sim.yaml``
and ``config/cost.yaml`` are those defaults written out (``python -m sim_bridge.config`` regenerates
them, a test checks they agree) so a user can copy and edit them, and the ROS node can load them as
parameters (nested maps become dotted parameter names, e.g. ``controller.vmc.kp_n_per_m``).
"""
from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import yaml

from .actuators import ActuatorParameters
from .controller import ControllerParameters
from .cost import CostWeights, FailureCriteria
from .robots import RobotSpec, load_robot_spec, robots_dir
from .simulation import PhysicsVariant, SimConfig


def _to_plain(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj):
        return {f.name: _to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, tuple):
        return [_to_plain(v) for v in obj]
    return obj


def _from_plain(cls: type, data: dict[str, Any], where: str, base: Any = None) -> Any:
    """An instance of dataclass ``cls``: ``base`` (default: its defaults) with ``data``'s values."""
    if not isinstance(data, dict):
        raise ValueError(f"{where}: expected a mapping, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = set(data) - set(fields)
    if unknown:
        raise ValueError(f"{where}: unknown parameter(s) {sorted(unknown)}; known: {sorted(fields)}")
    kwargs = {}
    defaults = cls() if base is None else base
    for name, value in data.items():
        current = getattr(defaults, name)
        if dataclasses.is_dataclass(current):
            kwargs[name] = _from_plain(type(current), value, f"{where}.{name}", current)
        elif isinstance(current, tuple):
            if not isinstance(value, (list, tuple)) or len(value) != len(current):
                raise ValueError(f"{where}.{name}: expected a list of {len(current)} values")
            kwargs[name] = tuple(type(c)(v) for c, v in zip(current, value))
        elif isinstance(current, bool):
            kwargs[name] = bool(value)
        elif isinstance(current, (int, float)) and current is not None:
            kwargs[name] = type(current)(value)
        else:
            kwargs[name] = value
    return dataclasses.replace(defaults, **kwargs)


def _params(doc: dict[str, Any], path: Path) -> dict[str, Any]:
    if not isinstance(doc, dict) or len(doc) != 1:
        raise ValueError(f"{path}: expected one node key (e.g. '/**') holding ros__parameters")
    node = next(iter(doc.values()))
    if not isinstance(node, dict) or "ros__parameters" not in node:
        raise ValueError(f"{path}: missing ros__parameters")
    return node["ros__parameters"] or {}


def sim_config_for(robot: str | Path | RobotSpec | None = None) -> SimConfig:
    """The SimConfig of a robot (default StarlETH): the defaults with its ``robot.yaml``'s ``sim``,
    ``cost`` and ``actuators`` overrides (:mod:`sim_bridge.robots`); ``config.robot`` names it."""
    spec = load_robot_spec(robot)
    config = SimConfig(robot=spec.name if spec.folder.parent == robots_dir() else str(spec.folder))
    where = f"{spec.folder / 'robot.yaml'}"
    _apply_sim(config, dict(spec.sim), f"{where}: sim")
    if spec.cost:
        config.cost = _from_plain(CostWeights, dict(spec.cost), f"{where}: cost", config.cost)
    if spec.actuators:
        config.actuators = _from_plain(ActuatorParameters, dict(spec.actuators), f"{where}: actuators", config.actuators)
    return config


def _apply_sim(config: SimConfig, p: dict[str, Any], where: str, strict: bool = True) -> None:
    unknown = sorted(set(p) - {"controller", "failure", "physics"})
    if unknown and strict:  # (a node's parameter file may hold its other parameters beside these)
        raise ValueError(f"{where}: unknown parameter(s) {unknown}; known: controller, failure, physics")
    if "controller" in p:
        config.controller = _from_plain(ControllerParameters, p["controller"], "controller", config.controller)
    if "failure" in p:
        config.failure = _from_plain(FailureCriteria, p["failure"], "failure", config.failure)
    if "physics" in p:
        config.physics = PhysicsVariant.named(str(p["physics"]))


def load_sim_config(sim_yaml: str | Path | None = None, cost_yaml: str | Path | None = None,
                    robot: str | Path | RobotSpec | None = None) -> SimConfig:
    """SimConfig from parameter files (either may be None: the robot's values, :func:`sim_config_for`),
    on top of ``robot``'s (default StarlETH): what a file names replaces the robot's value."""
    config = sim_config_for(robot)
    if sim_yaml is not None:
        _apply_sim(config, _params(yaml.safe_load(Path(sim_yaml).read_text()), Path(sim_yaml)), str(sim_yaml),
                   strict=False)
    if cost_yaml is not None:
        p = _params(yaml.safe_load(Path(cost_yaml).read_text()), Path(cost_yaml))
        if "cost" in p:
            config.cost = _from_plain(CostWeights, p["cost"], "cost", config.cost)
    return config


def dump_defaults() -> tuple[str, str]:
    """The default parameter files' text (sim.yaml, cost.yaml)."""
    c = SimConfig()
    sim = {"/**": {"ros__parameters": {"physics": c.physics.name, "controller": _to_plain(c.controller),
                                        "failure": _to_plain(c.failure)}}}
    cost = {"/**": {"ros__parameters": {"cost": _to_plain(c.cost)}}}
    head_sim = ("# StarlETH simulation + onboard trot controller (sim_bridge). Generated from the dataclass\n"
                "# defaults by `python -m sim_bridge.config`; sources and units in sim_bridge/controller.py.\n")
    head_cost = ("# Weights of the paper's eq. (9) (sim_bridge/cost.py documents each term and its unit).\n"
                 "# Generated by `python -m sim_bridge.config`.\n")
    return (head_sim + yaml.safe_dump(sim, sort_keys=False, default_flow_style=None),
            head_cost + yaml.safe_dump(cost, sort_keys=False, default_flow_style=None))


def default_config_dir() -> Path:
    """The repository's / installed share ``config`` directory holding sim.yaml and cost.yaml."""
    here = Path(__file__).resolve().parent.parent / "config"
    return here


if __name__ == "__main__":  # regenerate config/sim.yaml and config/cost.yaml
    sim_text, cost_text = dump_defaults()
    out = default_config_dir()
    (out / "sim.yaml").write_text(sim_text)
    (out / "cost.yaml").write_text(cost_text)
