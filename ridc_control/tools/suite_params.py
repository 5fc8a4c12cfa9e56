"""The suite nodes' declared parameters, for the tools that check a run's settings before they
start anything (``ridc-experiment``, ``ridc-sim``).

The names, types and bounds are the nodes' own :class:`~ridc_control.nodes.base_node.ParamSpec`
lists, and a value is checked with the same :meth:`ParamSpec.validated` and the same
build step (plant, law, trajectory) as a node applies at start-up and to a runtime change, so a
setting the launcher accepts is one the node accepts.
"""
from __future__ import annotations

from functools import lru_cache

from ..scenario import (NODES, ScenarioError, build_law, build_plant, build_trajectory, closest,
                        initial_state, load_scenario)

__all__ = ["node_specs", "known_parameters", "validate_node_params"]


@lru_cache(maxsize=1)
def node_specs() -> dict:
    """``{node: {name: ParamSpec}}`` for plant, controller and trajectory (their declarations)."""
    from ..nodes.controller_node import controller_specs
    from ..nodes.plant_node import plant_specs
    from ..nodes.trajectory_node import trajectory_specs
    study = load_scenario("study")
    makers = {"plant": plant_specs, "controller": controller_specs, "trajectory": trajectory_specs}
    return {node: {s.name: s for s in makers[node](study[node])} for node in NODES}


def known_parameters() -> dict:
    """``{node: set of parameter names}``, for :func:`ridc_control.scenario.load_scenario`."""
    return {node: set(specs) for node, specs in node_specs().items()}


def _build(node, values):
    if node == "plant":
        build_plant(values)
        initial_state(values)
    elif node == "controller":
        build_law(values)
    else:
        build_trajectory(values)


def validate_node_params(node: str, values: dict, what: str = "") -> dict:
    """``values`` (``{name: value}`` of one node) coerced and checked as the node checks them;
    returns the coerced dict. ScenarioError ``"<what>/<node> <reason>"`` on the first problem.
    Names the node does not declare are an error too."""
    specs = node_specs()[node]
    out = dict(values)
    prefix = f"{what}/{node}: " if what else f"/{node}: "
    for name, value in values.items():
        spec = specs.get(name)
        if spec is None:
            raise ScenarioError(f"{prefix}no parameter {name!r}{closest(name, specs)}")
        try:
            out[name] = spec.validated(value)
        except ValueError as exc:
            raise ScenarioError(f"{prefix}{exc}") from None
    full = {name: spec.default for name, spec in specs.items()}
    full.update(out)
    from ..nodes.base_node import joint_count_reason
    reason = joint_count_reason(specs, full)
    if reason:
        raise ScenarioError(f"{prefix}{reason}")
    try:
        _build(node, full)
    except (ValueError, ArithmeticError) as exc:
        raise ScenarioError(f"{prefix}{exc}") from None
    return out
