"""Where a result came from: the installed package version and the git commit of the source tree,
stored with bags, sweeps and tuning studies."""
from __future__ import annotations

import subprocess
from pathlib import Path

__all__ = ["package_version", "git_commit"]


def package_version() -> str:
    """The installed ridc_control version, or "unknown" (a bare source tree)."""
    try:
        from importlib.metadata import version
        return version("ridc_control")
    except Exception:  # noqa: BLE001 - any failure means: not installed as a distribution
        return "unknown"


def git_commit() -> str:
    """HEAD of the git checkout this module lives in, or "unknown" (an install space, no git)."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent,
                             capture_output=True, text=True, timeout=5)
        return out.stdout.strip() if out.returncode == 0 else "unknown"
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"
