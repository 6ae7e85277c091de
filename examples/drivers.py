"""Example driver classes for `run_graph.py drive --driver examples.drivers:NAME`.

A driver is any class with ``act(observation) -> Control`` (and optionally ``reset()``);
the generic driver node wraps it. See adverse_ros/drivers/base.py for Observation.
"""
import time

from adverse_ros.contract import Control
from adverse_ros.drivers.base import Driver


class GentleRight(Driver):
    """Drives blind: a little throttle and a slight right steer, whatever it sees."""

    name = "gentle_right"

    def act(self, obs):
        return Control(steer=0.05, throttle=0.4 if obs.speed_mps < 5.0 else 0.0)


class Frozen(Driver):
    """Never answers (a driver that hung): the world must end with driver_timeout."""

    name = "frozen"

    def act(self, obs):
        time.sleep(3600)
        return Control()
