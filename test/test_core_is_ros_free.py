"""The numerical core imports and runs without ROS: no module of it pulls in rclpy."""
import ast
import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CORE = ["ridc_sim.arm", "ridc_sim.friction", "ridc_sim.plant",
        "ridc_control.fuzzy", "ridc_control.hinf", "ridc_control.laws", "ridc_control.trajectories",
        "ridc_control.metrics", "ridc_control.scenario", "ridc_control.simulation"]


def test_rclpy_is_installed_here():
    """Otherwise the import test below could not fail: it must be able to find rclpy."""
    if importlib.util.find_spec("rclpy") is None:
        pytest.skip("rclpy is not installed in this environment")
    out = subprocess.run([sys.executable, "-c", "import rclpy, sys; print('rclpy' in sys.modules)"],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)
    if out.returncode != 0:
        pytest.skip(f"rclpy is installed but does not import here: {out.stderr.strip()[-200:]}")
    assert out.stdout.strip() == "True", out.stderr


def test_core_imports_without_rclpy():
    code = ("import sys\n"
            f"mods = {CORE!r}\n"
            "import importlib\n"
            "for m in mods:\n"
            "    importlib.import_module(m)\n"
            "bad = sorted(k for k in sys.modules if k == 'rclpy' or k.startswith('rclpy.'))\n"
            "ros = sorted(k for k in sys.modules if k.split('.')[0] in ('rclpy', 'rosidl_runtime_py', 'rcl_interfaces'))\n"
            "print('OK' if not bad and not ros else 'ROS:' + ','.join(bad + ros))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "OK", out.stdout


def _module_file(name):
    return ROOT / (name.replace(".", "/") + ".py")


@pytest.mark.parametrize("name", CORE + ["ridc_sim", "ridc_control"])
def test_core_sources_do_not_import_rclpy(name):
    path = _module_file(name)
    if not path.exists():
        path = ROOT / name / "__init__.py"
    assert path.exists(), path
    text = path.read_text()
    assert "import rclpy" not in text and "from rclpy" not in text
    # also through the syntax tree (catches "import os, rclpy" and aliased or nested imports)
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.Import):
            assert not any(a.name.split(".")[0] == "rclpy" for a in node.names), (path, node.lineno)
        elif isinstance(node, ast.ImportFrom) and node.module:
            assert node.module.split(".")[0] != "rclpy", (path, node.lineno)
