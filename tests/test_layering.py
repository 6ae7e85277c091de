"""Layering: the core is ROS-free, and inside it every import points down.

    contract, errors          <- everything (they import nothing of the project but errors)
    world                     never imports drivers, learning, the campaign or the ROS parts
    drivers                   never imports world or learning
    learning                  above world and drivers
    whitebox                  above world and drivers; world, drivers and search never import it
    patterns                  below world, drivers, search, recording and attack
    recording                 below attack, study and reports
    attack                    below study and reports
    rosio -> nodes -> cli     the ROS glue never imports nodes or cli; nodes never import cli

and no two modules import each other, directly or round a circle, not even from inside a
function (a lazy import is still a dependency).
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


def module_name(path: Path, root: Path = REPO) -> str:
    rel = path.relative_to(root).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def imported_names(path: Path, root: Path = REPO) -> list[tuple[str, list[str]]]:
    """Every import anywhere in a file (module body, functions, classes), as (base, [base.name
    for each name]) with relative imports resolved: ``import a.b`` is ('a.b', []) and
    ``from a import b, c`` is ('a', ['a.b', 'a.c'])."""
    mod = module_name(path, root)
    package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(a.name, []) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            found.append((base, [f"{base}.{a.name}" for a in node.names]))
    return found


def project_imports(path: Path, root: Path = REPO) -> set[str]:
    """Absolute names of the project modules a file imports (relative imports resolved)."""
    names = {n for base, subs in imported_names(path, root) for n in (base, *subs)}
    return {n for n in names if n.split(".")[0] in PACKAGES}


def all_modules(root: Path = REPO):
    for pkg in PACKAGES:
        for path in sorted((root / pkg).rglob("*.py")):
            yield module_name(path, root), path


def import_graph(root: Path, packages) -> dict[str, set[str]]:
    """module -> the modules of ``packages`` under ``root`` it imports, function-level imports
    included. ``from pkg import mod`` points at pkg.mod, not at pkg: the package is only
    reached when a name is not a module of it."""
    paths = {module_name(p, root): p
             for pkg in packages for p in sorted((root / pkg).rglob("*.py"))}
    graph = {}
    for mod, path in paths.items():
        edges = set()
        for base, subs in imported_names(path, root):
            modules = [s for s in subs if s in paths]
            edges |= set(modules)
            if base in paths and len(modules) < max(1, len(subs)):
                edges.add(base)
        graph[mod] = edges - {mod}
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


# importer -> what it must never import (package prefixes)
ABOVE_THE_WORLD = ("adverse_ros.drivers", "adverse_ros.learning", "adverse_ros.attack",
                   "adverse_ros.recording", "adverse_ros.reports", "adverse_ros.study",
                   "adverse_ros.closed_loop", "adverse_ros.whitebox", "adverse_ros.envs")
FORBIDDEN = {
    "adverse_ros": ("rosio", "nodes", "cli"),
    "adverse_ros.world": ABOVE_THE_WORLD,
    "adverse_ros.drivers": ("adverse_ros.world", "adverse_ros.learning", "adverse_ros.attack",
                            "adverse_ros.recording", "adverse_ros.whitebox"),
    "adverse_ros.search": ("adverse_ros.world", "adverse_ros.drivers", "adverse_ros.attack",
                           "adverse_ros.recording", "adverse_ros.whitebox"),
    "adverse_ros.patterns": ("adverse_ros.world", "adverse_ros.drivers", "adverse_ros.attack",
                             "adverse_ros.recording", "adverse_ros.search"),
    "adverse_ros.recording": ("adverse_ros.attack", "adverse_ros.study", "adverse_ros.reports"),
    "adverse_ros.attack": ("adverse_ros.study", "adverse_ros.reports"),
    "rosio": ("nodes", "cli"),
    "nodes": ("cli",),
}
# The leaves import nothing of the project but the errors.
LEAVES = ("adverse_ros.contract", "adverse_ros.errors")


def _under(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def violations(root: Path = REPO) -> list[str]:
    out = []
    for mod, path in all_modules(root):
        imports = project_imports(path, root)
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


def test_the_checker_sees_a_violation(tmp_path):
    """A module of the world that imports the drivers, and one of recording that imports the
    attack, are reported in a copy of the layout (the rule can fail; the source tree is
    never written)."""
    for pkg in ("adverse_ros", "adverse_ros/world", "adverse_ros/recording"):
        (tmp_path / pkg).mkdir(parents=True, exist_ok=True)
        (tmp_path / pkg / "__init__.py").write_text("")
    (tmp_path / "adverse_ros/world/probe.py").write_text("from ..drivers.base import Driver\n")
    (tmp_path / "adverse_ros/recording/probe.py").write_text(
        "def late():\n    from adverse_ros.attack import store\n")
    found = violations(tmp_path)
    assert "adverse_ros.world.probe imports adverse_ros.drivers.base" in found
    assert "adverse_ros.recording.probe imports adverse_ros.attack.store" in found
    assert {v.split(" imports ")[0] for v in found} == {"adverse_ros.world.probe",
                                                        "adverse_ros.recording.probe"}


def test_no_import_circle_even_through_function_level_imports():
    assert circles(import_graph(REPO, PACKAGES)) == []


def test_the_circle_finder_sees_a_circle_through_a_function_level_import(tmp_path):
    """pkg.a imports pkg.b at the top; pkg.b imports pkg.a inside a function: a circle.
    pkg.c takes a name from the package (``from pkg import VERSION``), which is no module."""
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("VERSION = 1\n")
    (pkg / "a.py").write_text("from pkg import b\n")
    (pkg / "b.py").write_text("def late():\n    from . import a\n    return a\n")
    (pkg / "c.py").write_text("import json\nfrom pkg import VERSION\nfrom pkg.b import late\n")
    graph = import_graph(tmp_path, ("pkg",))
    assert graph["pkg.c"] == {"pkg", "pkg.b"}
    assert circles(graph) == [["pkg.a", "pkg.b"]]
    (pkg / "b.py").write_text("def late():\n    return None\n")     # the circle cut
    assert circles(import_graph(tmp_path, ("pkg",))) == []


@pytest.mark.parametrize("pkg", ["adverse_ros/world", "adverse_ros/drivers", "adverse_ros/learning",
                                 "adverse_ros/search", "adverse_ros/attack", "adverse_ros/recording",
                                 "adverse_ros/patterns", "rosio", "nodes", "cli"])
def test_every_package_is_a_regular_package(pkg):
    assert (REPO / pkg / "__init__.py").is_file()


def test_a_node_process_starts_without_the_subcommands_imports():
    """Every graph node starts as `python -m cli.die_with_parent NODE`: the `cli` package
    must not bring in what only a subcommand uses (it cost each node about 2 s of CPU)."""
    heavy = ("cli.attack", "cli.study", "adverse_ros.search", "scipy.stats", "torch")
    code = ("import sys, cli.die_with_parent\n"
            f"print(' '.join(m for m in {heavy!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True,
                         text=True, check=True).stdout
    assert out.strip() == "", f"imported with the node launcher: {out.strip()}"
