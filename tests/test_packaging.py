"""The wheel ships every package of the project (core subpackages, ROS glue, nodes, CLI)."""
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_wheel_contains_every_package(tmp_path):
    # Built from a copy: setuptools leaves build/ and *.egg-info in the source tree.
    src = tmp_path / "src"
    src.mkdir()
    shutil.copy(REPO / "pyproject.toml", src)
    for top in ("adverse_ros", "rosio", "nodes", "cli"):
        shutil.copytree(REPO / top, src / top, ignore=shutil.ignore_patterns("__pycache__"))
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                        "--no-input", "--disable-pip-version-check", "-q", "-w", str(tmp_path),
                        str(src)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    wheel, = tmp_path.glob("adverse_ros-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    packages = sorted(str(p.parent.relative_to(REPO)) for top in ("adverse_ros", "rosio", "nodes", "cli")
                      for p in (REPO / top).rglob("__init__.py"))
    assert len(packages) >= 8
    missing = [p for p in packages if f"{p}/__init__.py" not in names]
    assert missing == []
    modules = [str(p.relative_to(REPO)) for top in ("adverse_ros", "rosio", "nodes", "cli")
               for p in (REPO / top).rglob("*.py")]
    assert [m for m in modules if m not in names] == []
    entry = next(n for n in names if n.endswith("entry_points.txt"))
    assert "adverse-ros = cli:main" in zipfile.ZipFile(wheel).read(entry).decode()
