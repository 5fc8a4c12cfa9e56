"""The parameter schema (ridc_control/params.py) is the one place a parameter is declared: its
default reaches the node declarations, ridc-sim, the scenario builder and the sweep check; the
shipped scenario files and docs/parameters.md agree with it; ridc-sim checks without rclpy."""
from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
import yaml

from conftest import ROOT
from ridc_control import params as schema
from ridc_control import params_doc
from ridc_control import scenario as sc
from ridc_control.sweep import SweepSpecError, parse_spec

# one parameter per node, none of which a bare scenario file sets: (node, name, new default)
CHANGES = [("plant", "friction.coulomb", [3.0, 3.0]), ("controller", "kp", [90.0, 90.0]),
           ("trajectory", "sine.amplitude", [0.8, 0.8]), ("recorder", "qos_depth", 123)]


def _change_defaults(monkeypatch):
    """Change each default of CHANGES in the schema alone (nothing else is touched)."""
    for node, name, value in CHANGES:
        new = dataclasses.replace(schema.spec(node, name), default=value)
        monkeypatch.setitem(schema.SCHEMA[node], name, new)


def _bare_scenario(tmp_path):
    """A scenario file that sets only its name: every other value is the schema's default."""
    path = tmp_path / "bare.yaml"
    path.write_text(yaml.safe_dump({"plant": {"ros__parameters": {"scenario": "bare"}},
                                    "controller": {"ros__parameters": {}},
                                    "trajectory": {"ros__parameters": {}}}))
    return path


def test_a_default_changed_in_the_schema_reaches_sim_scenarios_and_sweeps(monkeypatch, tmp_path):
    _change_defaults(monkeypatch)
    bare = _bare_scenario(tmp_path)
    # the scenario builder
    p = sc.load_scenario(str(bare))
    np.testing.assert_array_equal(sc.build_plant(p["plant"]).friction.coulomb, [3.0, 3.0])
    np.testing.assert_array_equal(sc.build_law(p["controller"]).kp, [90.0, 90.0])
    q, _, _ = sc.build_trajectory(p["trajectory"])(np.pi / 2)
    assert q[0] == pytest.approx(0.8, abs=1e-15)
    # ridc-sim: the objects its run is built from
    from ridc_control.tools import sim
    built = {}

    def spy(plant, law, trajectory, q0, qd0, duration, dt, progress=None):
        built.update(plant=plant, law=law, trajectory=trajectory)
        return real(plant, law, trajectory, q0, qd0, duration, dt, progress)
    real = sim.simulate
    monkeypatch.setattr(sim, "simulate", spy)
    summary, _ = sim.run_one("ffc", str(bare), duration=0.01)
    assert "diverged" not in summary
    np.testing.assert_array_equal(built["plant"].friction.coulomb, [3.0, 3.0])
    np.testing.assert_array_equal(built["law"].kp, [90.0, 90.0])
    assert built["trajectory"](np.pi / 2)[0][0] == pytest.approx(0.8, abs=1e-15)
    # the sweep spec check: a relative draw multiplies the new default
    spec = parse_spec({"scenario": str(bare), "laws": ["ffc"], "samples": 1, "seed": 1,
                       "parameters": {
                           "plant.friction.coulomb": {"dist": "choice", "values": [2.0],
                                                      "relative": True},
                           "controller.kp": {"dist": "choice", "values": [1.0], "relative": True},
                           "trajectory.sine.amplitude": {"dist": "choice", "values": [1.0],
                                                         "relative": True}}})
    assert [d.base for d in spec.parameters] == [[3.0, 3.0], [90.0, 90.0], [0.8, 0.8]]
    # the node declarations (the spec lists the nodes declare, read when a node starts)
    for node, name, value in CHANGES:
        assert {s.name: s.default for s in schema.specs(node)}[name] == value


def test_a_default_changed_in_the_schema_is_what_the_nodes_declare(monkeypatch, ros_env, tmp_path):
    """The in-process check of the declarations: each node built under rclpy declares the new
    default with the schema's descriptor."""
    rclpy = pytest.importorskip("rclpy")
    from rclpy.signals import SignalHandlerOptions

    from ridc_control.nodes.controller_node import ControllerNode
    from ridc_control.nodes.plant_node import PlantNode
    from ridc_control.nodes.recorder_node import Recorder
    from ridc_control.nodes.trajectory_node import TrajectoryNode
    _change_defaults(monkeypatch)
    monkeypatch.chdir(tmp_path)   # the recorder creates its bag here
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    nodes = []
    try:
        for make in (PlantNode, ControllerNode, TrajectoryNode, Recorder):
            nodes.append(make())
        for ros_node, (node, name, value) in zip(nodes, CHANGES):
            declared = ros_node.get_parameter(name).value
            assert (list(declared) if isinstance(value, list) else declared) == value
            assert ros_node.describe_parameter(name).description == \
                schema.spec(node, name).description
        assert list(nodes[0].plant.friction.coulomb) == [3.0, 3.0]
        assert list(nodes[1].law.kp) == [90.0, 90.0]
    finally:
        for node in nodes:
            if isinstance(node, Recorder):
                node.close()
            node.destroy_node()
        rclpy.try_shutdown()


def _file_values(name):
    raw = sc.load_params(sc.scenario_path(name))
    return {node: raw.get(node, {}) for node in schema.SCENARIO_NODES}


def test_study_yaml_holds_the_schema_defaults_and_the_parameters_paper_yaml_sets():
    """config/study.yaml is explicit, not a source of defaults: a value in it that differs from
    the schema's default (a torque limit, a gain, a friction coefficient) fails here."""
    study, paper = _file_values("study"), _file_values("paper")
    for node in schema.SCENARIO_NODES:
        assert set(study[node]) == set(paper[node]), node
        for name, value in study[node].items():
            assert schema.spec(node, name).validated(value) == schema.spec(node, name).default, \
                f"config/study.yaml {node}.{name} = {value!r} is not the schema's default"


@pytest.mark.parametrize("name", sc.SCENARIOS + sc.URDF_SCENARIOS)
def test_shipped_scenarios_validate_against_the_schema(name):
    if name in sc.URDF_SCENARIOS:
        pytest.importorskip("pinocchio")
    p = sc.load_scenario(name)
    for node in schema.SCENARIO_NODES:
        assert set(p[node]) == set(schema.SCHEMA[node])   # complete: the defaults under the file
        sc.validate_node_params(node, p[node], what=name)


def test_docs_parameters_md_is_current():
    text = (ROOT / "docs" / "parameters.md").read_text(encoding="utf-8")
    assert text == params_doc.markdown() + "\n", \
        "regenerate: python -m ridc_control.params_doc > docs/parameters.md"


def test_each_unit_is_the_one_the_description_states():
    for node in schema.NODES:
        for s in schema.specs(node):
            assert s.node == node and s.sweep in ("vary", "batch", "no")
            if s.unit:
                d = s.description
                assert f"[{s.unit}" in d or d.startswith(f"{s.unit},") or \
                    (s.unit == "s" and "seconds" in d), (s.key, s.unit, d)


def test_roles_are_read_from_the_schema():
    assert schema.launcher_set("controller") == {"law": "--law", "mode": "--mode", "dt": "--rate"}
    assert schema.launcher_set("plant")["autostart"] == "" and schema.launcher_set("recorder") == {}
    flat = schema.coerce_declared("plant", {"substeps": 4, "dt": 1, "torque_limit": [5, 5],
                                            "autostart": True, "other": 3})
    assert flat == {"substeps": 4, "dt": 1.0, "torque_limit": [5.0, 5.0], "autostart": True,
                    "other": 3}
    assert type(flat["dt"]) is float and type(flat["substeps"]) is int
    assert schema.sweep_role("plant.integrator") == "batch" and schema.sweep_role("plant.x") is None
    with pytest.raises(SweepSpecError, match="not a parameter of a batched offline run"):
        parse_spec({"scenario": "study", "laws": ["ffc"], "samples": 1, "seed": 1, "parameters": {
            "plant.command_timeout": {"dist": "uniform", "low": 1, "high": 2}}})


def test_a_search_space_entry_without_a_range_takes_the_schema_s():
    from ridc_control.tune import parse_tune_spec
    raw = {"scenario": "study", "laws": ["fbc"], "trials": 2, "samples": 1, "seed": 1,
           "uncertainty": str(ROOT / "config" / "sweeps" / "robustness.yaml"),
           "search_space": {"controller.kp": {}, "controller.kv": {"low": 10.0, "high": 30.0}}}
    kp, kv = parse_tune_spec(raw).space
    search = schema.tunable()["controller.kp"]
    assert (kp.low, kp.high, kp.log) == (search.low, search.high, search.log)
    assert (kv.low, kv.high, kv.log) == (10.0, 30.0, False)


@pytest.mark.parametrize("arg, reason", [
    ("plant.torque_limit=[-1, -1]", "torque_limit entries must lie in [0, "),
    ("controller.kpp=[1, 1]", "controller has no parameter 'kpp' (did you mean 'kp'?)"),
    ("trajectory.sine.omega=[1.0]", "sine.omega must have 2 entries, got 1"),
])
def test_ridc_sim_checks_names_and_values_without_rclpy(arg, reason):
    code = ("import sys; sys.modules['rclpy'] = None\n"   # any import of rclpy fails
            "from ridc_control.tools.sim import main\n"
            f"sys.exit(main(['--duration', '0.01', '--set', {arg!r}]))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                         timeout=300)
    assert out.returncode == 2, out.stderr
    assert reason in out.stderr and "Traceback" not in out.stderr, out.stderr
