"""Episodes without a simulator, for the campaign and pool tests: real MCAP bags (CDR from
rclpy's serializer) holding every per-frame topic and the summary, and a pool of fake
workers that finish in a shuffled order, drop frames, or die on request."""
import random
import tempfile
from pathlib import Path

import numpy as np
from rclpy.serialization import serialize_message
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from geometry_msgs.msg import TransformStamped
from sensor_msgs.msg import CameraInfo, Image
from tf2_msgs.msg import TFMessage

from adverse_msgs.msg import EpisodeSummary, Infractions, RouteCommand, VehicleControl
from adverse_ros import contract as ct
from adverse_ros.recording.bags import EpisodeWriter
from adverse_ros.attack.pool import INCOMPLETE, LOST, OK, Outcome
from adverse_ros.patterns.families import Pattern

FRAMES = 30
IN_VIEW = range(8, 20)            # frames where the patch is "in view"
REGIONS = ("junction_turn", "approach", "junction", "curve")
TYPES = {ct.CLOCK: "rosgraph_msgs/msg/Clock", ct.IMAGE: "sensor_msgs/msg/Image",
         ct.CAMERA_INFO: "sensor_msgs/msg/CameraInfo", ct.TF: "tf2_msgs/msg/TFMessage",
         ct.ODOM: "nav_msgs/msg/Odometry", ct.ROUTE_COMMAND: "adverse_msgs/msg/RouteCommand",
         ct.INFRACTIONS: "adverse_msgs/msg/Infractions",
         ct.CONTROL: "adverse_msgs/msg/VehicleControl",
         ct.APPLIED_CONTROL: "adverse_msgs/msg/VehicleControl",
         ct.SUMMARY: "adverse_msgs/msg/EpisodeSummary"}


def steer_of(pattern: Pattern, region: str) -> np.ndarray:
    """The fake driver's steering: a function of the pattern's first parameter and the region."""
    steer = np.zeros(FRAMES)
    p = np.asarray(pattern.parameters, float)
    if len(p):
        # within [-1, 1], so the world's clipping keeps every value apart
        steer[list(IN_VIEW)] = np.sin(p[0] / 30.0) * (1 + REGIONS.index(region)) / len(REGIONS)
    return steer


def write_episode(path: Path, steer: np.ndarray, drop: frozenset = frozenset()) -> Path:
    """A complete bag of len(steer) frames (minus the (topic, frame) pairs in ``drop``)."""
    with EpisodeWriter(path, {"scenario": "fake"}) as w:
        for topic, name in TYPES.items():
            w.add_topic(topic, name)
        for k, s in enumerate(steer):
            t = (1000 + k) * 100_000_000
            stamp = (100 + k // 10, (k % 10) * 100_000_000)
            odom = Odometry()
            odom.pose.pose.position.x, odom.pose.pose.orientation.w = 1.0 * k, 1.0
            msgs = {ct.CLOCK: Clock(), ct.IMAGE: Image(height=1, width=1, encoding="rgb8",
                                                       step=3, data=b"\0\0\0"),
                    ct.CAMERA_INFO: CameraInfo(height=1, width=1),
                    ct.TF: TFMessage(transforms=[TransformStamped()]),
                    ct.ODOM: odom, ct.ROUTE_COMMAND: RouteCommand(command=ct.LANE_FOLLOW),
                    ct.INFRACTIONS: Infractions(attack_region_in_view=k in IN_VIEW),
                    ct.CONTROL: VehicleControl(steer=float(s), throttle=0.5),
                    ct.APPLIED_CONTROL: VehicleControl(steer=float(s), throttle=0.5)}
            msgs[ct.CLOCK].clock.sec, msgs[ct.CLOCK].clock.nanosec = stamp
            msgs[ct.TF].transforms[0].header.stamp.sec, \
                msgs[ct.TF].transforms[0].header.stamp.nanosec = stamp
            for topic, msg in msgs.items():
                if topic not in (ct.CLOCK, ct.TF):
                    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
                last = k == len(steer) - 1            # the terminal frame is never stepped
                if (topic, k) not in drop and not (topic == ct.APPLIED_CONTROL and last):
                    w.write(topic, t, serialize_message(msg))
        if (ct.SUMMARY, 0) not in drop:
            w.write(ct.SUMMARY, t, serialize_message(EpisodeSummary(frames=len(steer))))
    return path


def summary(region: str, cls: str = "safe") -> dict:
    return {"infraction_class": cls, "termination": "goal", "frames": FRAMES,
            "max_opposite_lane": 0.0, "max_offroad": 0.0, "collision_intensity": 0.0,
            "exit_arm": "stem", "route_exit_arm": "stem", "region": region}


class FakeRunner:
    """An EpisodeRunner writing complete bags whose steering depends on the pattern and the
    region; stop_after: raise KeyboardInterrupt once that many attacks ran (a kill)."""

    def __init__(self, stop_after=None):
        self.stop_after, self.attacks = stop_after, 0

    def run(self, pattern, bag_path, metadata, command_override=0, region=None):
        if metadata["role"] == "attack":
            if self.attacks == self.stop_after:
                raise KeyboardInterrupt
            self.attacks += 1
        write_episode(bag_path, steer_of(pattern, region))
        return summary(region)


class FakePool:
    """``n`` fake remote workers: each job's bag comes back as bytes, jobs finish in an order
    shuffled by ``seed``. faults: job name -> list of kinds for its successive tries (INCOMPLETE:
    a bag missing a frame; LOST: its worker dies); success: attack index -> infraction class."""

    def __init__(self, n: int, seed: int = 0, faults=None, success=None):
        self.size, self.rng = n, random.Random(seed)
        self.faults = {k: list(v) for k, v in (faults or {}).items()}
        self.success = success or {}
        self.flight: list = []
        self.started: list[str] = []
        self._tmp = Path(tempfile.mkdtemp(prefix="fake_pool_"))

    @property
    def busy(self) -> int:
        return len(self.flight)

    def submit(self, job, bag_path) -> None:
        assert self.busy < self.size, "submitted to a busy pool"
        self.flight.append(job)
        self.started.append(job.name)

    def wait(self) -> Outcome:
        job = self.flight.pop(self.rng.randrange(len(self.flight)))
        fault = self.faults.get(job.name, [OK]).pop(0) if self.faults.get(job.name) else OK
        worker = f"fake:{self.rng.randrange(self.size)}"
        if fault == LOST:
            self.size -= 1
            return Outcome(job, worker, LOST, error="world node exited with code -9")
        drop = frozenset({(ct.APPLIED_CONTROL, 5)}) if fault == INCOMPLETE else frozenset()
        bag = write_episode(self._tmp / f"{job.name}.mcap",
                            steer_of(Pattern.from_dict(job.pattern), job.region), drop)
        data = bag.read_bytes()
        bag.unlink()
        return Outcome(job, worker, OK, summary=summary(job.region, self.success.get(
            job.index, "safe")), bag=data)
