"""The world node with a fault injected: World.step raises once, on its third call
(tests/graph/test_world_faults.py). Run like the node: python faulty_world.py --ros-args ..."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from adverse_ros.world.simulator import World  # noqa: E402
from nodes import world_node  # noqa: E402

_step, _calls = World.step, []


def failing_step(self, control):
    _calls.append(1)
    if len(_calls) == 3:
        raise RuntimeError("physics server lost (injected)")
    return _step(self, control)


World.step = failing_step

if __name__ == "__main__":
    world_node.main()
