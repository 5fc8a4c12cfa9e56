"""`colcon build` of this repository gives the layout `ros2 run ridc_control <name>` resolves:
<prefix>/lib/ridc_control/<name> executables, the ament index marker, package.xml and config."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXECUTABLES = ("plant_node", "controller_node", "trajectory_node", "recorder_node",
               "ridc-sim", "ridc-experiment", "ridc-analyze", "ridc-bench")


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory):
    colcon = Path(sys.executable).parent / "colcon"
    assert colcon.exists(), "colcon is part of requirements.txt; run 'make venv'"
    ws = tmp_path_factory.mktemp("ws")
    shutil.copytree(ROOT, ws / "src" / "ridc_control",
                    ignore=shutil.ignore_patterns(".venv", ".git", "build", "install", "log", "runs",
                                                  "__pycache__", "*.egg-info", ".pytest_cache"))
    env = {k: v for k, v in os.environ.items() if not k.startswith(("AMENT_", "COLCON_"))}
    res = subprocess.run([str(colcon), "build", "--base-paths", "src"], cwd=ws, env=env,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return ws / "install" / "ridc_control"


def test_layout(colcon_install):
    prefix = colcon_install
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / "ridc_control").is_file()
    assert (prefix / "share" / "ridc_control" / "package.xml").is_file()
    site = next((prefix / "lib").glob("python3*/site-packages"))
    for pkg in ("ridc_control", "ridc_sim"):
        assert (site / pkg / "__init__.py").is_file(), f"{pkg} not installed into {site}"
    for scenario in ("study", "paper"):
        assert (prefix / "share" / "ridc_control" / "config" / f"{scenario}.yaml").is_file()
    for name in EXECUTABLES:
        exe = prefix / "lib" / "ridc_control" / name
        assert exe.is_file() and os.access(exe, os.X_OK), f"{exe} missing or not executable"
    assert not (prefix / "bin").exists(), "ros2 run does not look in bin/: nothing belongs there"


def test_ament_index_resolves_and_runs(colcon_install):
    prefix = colcon_install
    site = next((prefix / "lib").glob("python3*/site-packages"))
    env = dict(os.environ, AMENT_PREFIX_PATH=str(prefix), PYTHONPATH=str(site))
    found = subprocess.run([sys.executable, "-c",
                            "from ament_index_python.packages import get_package_prefix as g, "
                            "get_package_share_directory as s; "
                            "print(g('ridc_control')); print(s('ridc_control'))"],
                           env=env, capture_output=True, text=True, check=True).stdout.split()
    assert Path(found[0]) == prefix
    assert Path(found[1]) == prefix / "share" / "ridc_control"
    # what `ros2 run ridc_control ridc-sim` would execute
    res = subprocess.run([str(Path(found[0]) / "lib" / "ridc_control" / "ridc-sim"), "--law", "idc",
                          "--duration", "0.2"], env=env, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "E_p" in res.stdout
