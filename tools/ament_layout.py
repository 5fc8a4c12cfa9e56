"""Give a pip-installed ridc_control the layout of a colcon install in the same prefix.

`pip install` puts console scripts in <prefix>/bin and, for an editable install, no data files
at all. `ros2 run` and ament_index_python look for
  <prefix>/share/ament_index/resource_index/packages/ridc_control   (the package marker)
  <prefix>/share/ridc_control/package.xml, config/*.yaml, launch/*.launch.py
  <prefix>/lib/ridc_control/<executable>                              (executables)
This script writes exactly those, for the prefix of the running interpreter (the venv).
"""
import shutil
import stat
import sys
from importlib.metadata import distribution
from pathlib import Path

PACKAGE = "ridc_control"


def main():
    root = Path(__file__).resolve().parents[1]
    prefix = Path(sys.prefix)
    marker = prefix / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE
    marker.parent.mkdir(parents=True, exist_ok=True)
    marker.write_text("")
    share = prefix / "share" / PACKAGE
    (share / "config").mkdir(parents=True, exist_ok=True)
    shutil.copy2(root / "package.xml", share / "package.xml")
    for f in sorted((root / "config").glob("*.yaml")):
        shutil.copy2(f, share / "config" / f.name)
    (share / "launch").mkdir(parents=True, exist_ok=True)
    for f in sorted((root / "launch").glob("*.launch.py")):
        shutil.copy2(f, share / "launch" / f.name)
    lib = prefix / "lib" / PACKAGE
    lib.mkdir(parents=True, exist_ok=True)
    names = [ep.name for ep in distribution(PACKAGE).entry_points if ep.group == "console_scripts"]
    bindir = Path(sys.executable).parent
    for name in names:
        src = bindir / name
        if not src.exists():
            sys.exit(f"{src} is missing: run 'pip install -e .' first")
        dst = lib / name
        shutil.copy2(src, dst)
        dst.chmod(dst.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    print(f"ament layout in {prefix}: {len(names)} executables in {lib}")


if __name__ == "__main__":
    main()
