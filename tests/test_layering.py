"""The core is ROS-free: every module of adverse_ros imports with rclpy and *_msgs blocked."""
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

PROBE = r"""
import importlib, pkgutil, sys
class Block:
    def find_spec(self, name, path=None, target=None):
        top = name.split('.')[0]
        if top in ('rclpy', 'rosidl_runtime_py', 'ament_index_python') or top.endswith('_msgs') \
                or top.endswith('_srvs') or top == 'nodes':
            raise ImportError('blocked ' + name)
sys.meta_path.insert(0, Block())
import adverse_ros
names = [m.name for m in pkgutil.walk_packages(adverse_ros.__path__, 'adverse_ros.')]
for n in names:
    importlib.import_module(n)
print(len(names))
"""


def test_core_imports_without_ros():
    r = subprocess.run([sys.executable, "-c", PROBE], cwd=REPO, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr[-1500:]
    assert int(r.stdout.strip().splitlines()[-1]) >= 20      # every module was imported
