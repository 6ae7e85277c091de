"""Layering: the core is ROS-free, and inside it every import points down.

    contract, errors          <- everything (they import nothing of the project but errors)
    world                     never imports drivers, learning, the campaign or the ROS parts
    drivers                   never imports world or learning
    learning                  above world and drivers
    whitebox                  above world and drivers; world, drivers and search never import it
    rosio -> nodes -> cli     the ROS glue never imports nodes or cli; nodes never import cli
"""
import ast
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("adverse_ros", "rosio", "nodes", "cli")

PROBE = r"""
import importlib, pkgutil, sys
class Block:
    def find_spec(self, name, path=None, target=None):
        top = name.split('.')[0]
        if top in ('rclpy', 'rosidl_runtime_py', 'ament_index_python', 'nodes', 'rosio', 'cli') \
                or top.endswith('_msgs') or top.endswith('_srvs'):
            raise ImportError('blocked ' + name)
sys.meta_path.insert(0, Block())
import adverse_ros
names = [m.name for m in pkgutil.walk_packages(adverse_ros.__path__, 'adverse_ros.')
         if not m.name.endswith('.__main__')]      # entry points run when imported
for n in names:
    importlib.import_module(n)
print(len(names))
"""


def test_core_imports_without_ros():
    r = subprocess.run([sys.executable, "-c", PROBE], cwd=REPO, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr[-1500:]
    assert int(r.stdout.strip().splitlines()[-1]) >= 25      # every module was imported


def module_name(path: Path) -> str:
    rel = path.relative_to(REPO).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def project_imports(path: Path) -> set[str]:
    """Absolute names of the project modules a file imports (relative imports resolved)."""
    mod = module_name(path)
    package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            names = [base] + [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        found |= {n for n in names if n.split(".")[0] in PACKAGES}
    return found


def all_modules():
    for pkg in PACKAGES:
        for path in sorted((REPO / pkg).rglob("*.py")):
            yield module_name(path), path


# importer -> what it must never import (module prefixes)
FORBIDDEN = {
    "adverse_ros": ("rosio", "nodes", "cli"),
    "adverse_ros.world": ("adverse_ros.drivers", "adverse_ros.learning", "adverse_ros.campaign",
                          "adverse_ros.store", "adverse_ros.replay", "adverse_ros.reports",
                          "adverse_ros.episode", "adverse_ros.whitebox"),
    "adverse_ros.drivers": ("adverse_ros.world", "adverse_ros.learning", "adverse_ros.campaign",
                            "adverse_ros.whitebox"),
    "adverse_ros.search": ("adverse_ros.world", "adverse_ros.drivers", "adverse_ros.campaign",
                           "adverse_ros.whitebox"),
    "rosio": ("nodes", "cli"),
    "nodes": ("cli",),
}
# The leaves import nothing of the project but the errors.
LEAVES = ("adverse_ros.contract", "adverse_ros.errors")


def _under(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def violations() -> list[str]:
    out = []
    for mod, path in all_modules():
        imports = project_imports(path)
        for importer, banned in FORBIDDEN.items():
            if _under(mod, importer):
                out += [f"{mod} imports {imp}" for imp in imports for b in banned
                        if _under(imp, b) and not _under(mod, b)]
        if mod in LEAVES:
            out += [f"{mod} imports {imp}" for imp in imports
                    if imp != "adverse_ros" and not _under(imp, "adverse_ros.errors")]
    return sorted(set(out))


def test_imports_point_down():
    assert violations() == []


def test_the_checker_sees_a_violation(tmp_path, monkeypatch):
    """A file of the world that imports drivers is reported (the rule can fail)."""
    bad = REPO / "adverse_ros" / "world" / "_layering_probe.py"
    bad.write_text("from ..drivers.base import Driver\n")
    try:
        assert any("adverse_ros.world._layering_probe imports adverse_ros.drivers" in v
                   for v in violations())
    finally:
        bad.unlink()


@pytest.mark.parametrize("pkg", ["adverse_ros/world", "adverse_ros/drivers", "adverse_ros/learning",
                                 "adverse_ros/search", "rosio", "nodes", "cli"])
def test_every_package_is_a_regular_package(pkg):
    assert (REPO / pkg / "__init__.py").is_file()
