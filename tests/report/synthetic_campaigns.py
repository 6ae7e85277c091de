"""Synthetic campaigns for the report tests: a real CampaignStore and real MCAP bags (CDR from
rclpy's serializer, schemas from adverse_ros.recording.bags), with made-up episodes whose numbers the
tests know. Episodes run along the real town's route of the scenario, so the map fits.
A module, not a conftest (tests/graph's `from conftest import` must keep finding its own):
test modules import the ``campaigns`` fixture from here."""
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Image

from adverse_msgs.msg import Infractions, RouteCommand, VehicleControl
from adverse_ros.recording.bags import EpisodeWriter
from adverse_ros.contract import CONTROL, IMAGE, INFRACTIONS, LANE_FOLLOW, ODOM, ROUTE_COMMAND
from adverse_ros.patterns.families import family
from adverse_ros.attack.store import CampaignStore
from adverse_ros.world.towns import load_town

FRAMES = 30
IN_VIEW = range(8, 20)          # frames where the patch is "in view"
TOWN, SCENARIO = "town_a", "right_turn"
TYPES = {IMAGE: (Image, "sensor_msgs/msg/Image"), ODOM: (Odometry, "nav_msgs/msg/Odometry"),
         INFRACTIONS: (Infractions, "adverse_msgs/msg/Infractions"),
         CONTROL: (VehicleControl, "adverse_msgs/msg/VehicleControl"),
         ROUTE_COMMAND: (RouteCommand, "adverse_msgs/msg/RouteCommand")}


def _stamp(msg, k):
    msg.header.stamp.sec, msg.header.stamp.nanosec = 100 + k // 10, (k % 10) * 100_000_000


def write_bag(path, steer, bar_px=None):
    """An episode of FRAMES frames along the scenario's route: steer (FRAMES,) [-1, 1]; camera
    frames are a grey gradient, with a black bar at column bar_px while the patch is in view."""
    route = load_town(TOWN).scenarios[SCENARIO].route.xy
    xy = route[np.linspace(0, len(route) // 2, FRAMES).astype(int)]
    with EpisodeWriter(path, {"scenario": SCENARIO}) as w:
        for topic, (_, name) in TYPES.items():
            w.add_topic(topic, name)
        for k in range(FRAMES):
            t = (100 * 10 + k) * 100_000_000
            img = np.tile(np.linspace(60, 200, 200, dtype=np.uint8)[None, :, None], (88, 1, 3))
            if bar_px is not None and k in IN_VIEW:
                img[40:88, bar_px:bar_px + 12] = 0
            msgs = {IMAGE: Image(height=88, width=200, encoding="rgb8", step=600,
                                 data=img.tobytes()),
                    ODOM: Odometry(), INFRACTIONS: Infractions(attack_region_in_view=k in IN_VIEW),
                    CONTROL: VehicleControl(steer=float(steer[k]), throttle=0.5),
                    ROUTE_COMMAND: RouteCommand(command=LANE_FOLLOW)}
            msgs[ODOM].pose.pose.position.x, msgs[ODOM].pose.pose.position.y = map(float, xy[k])
            msgs[ODOM].pose.pose.orientation.w = 1.0
            msgs[ODOM].twist.twist.linear.x = 5.0
            for topic, msg in msgs.items():
                _stamp(msg, k)
                w.write(topic, t, serialize_message(msg))
    return path


def make_campaign(folder, optimizer, attacks, pattern_family="single_line", driver="cil",
                  scenario=SCENARIO):
    """attacks: list of (parameters, objective, class). Each attack's steering departs from
    the baseline by its objective spread over the in-view frames."""
    store = CampaignStore(folder / "campaign.sqlite")
    store.ensure_config({"town": TOWN, "scenario": scenario, "weather": "clear_noon",
                         "driver": driver, "pattern_family": pattern_family, "n_lines": 3,
                         "objective": "abs_steer_diff", "optimizer": optimizer, "budget": len(attacks),
                         "seed": 0})
    base_steer = np.r_[np.zeros(20), np.linspace(0, 0.5, 10)]
    store.add_episode("baseline", frames=FRAMES, termination="goal",
                      bag_path=write_bag(folder / "bags" / "baseline.mcap", base_steer))
    space = family(pattern_family)
    for i, (params, objective, cls) in enumerate(attacks):
        steer = base_steer.copy()
        steer[list(IN_VIEW)] -= objective / len(IN_VIEW)
        bag = write_bag(folder / "bags" / f"attack_{i:04d}.mcap", steer,
                        bar_px=int(params[0]) % 180)
        store.add_episode("attack", index=i, parameters=params,
                          pattern=space.to_pattern(params).to_dict(), objective=objective,
                          infraction_class=cls, termination="goal" if cls == "safe" else cls,
                          frames=FRAMES, bag_path=bag)
    store.close()
    return folder


# Three of eight random attacks succeed; the grid repeats one success (2 unique of 3).
RANDOM = [([20, 30], 0.2, "safe"), ([150, 100], 1.4, "collision"), ([60, 170], 0.1, "safe"),
          ([90, 95], 2.1, "offroad"), ([10, 10], 0.3, "safe"), ([120, 60], 0.5, "safe"),
          ([100, 105], 1.9, "opposite_lane"), ([180, 150], 0.05, "safe")]
GRID = [([0, 0], 0.1, "safe"), ([100, 90], 1.7, "collision"), ([100, 90], 1.7, "collision"),
        ([200, 180], 0.2, "safe"), ([0, 180], 0.3, "safe"), ([200, 0], 1.1, "offroad")]


@pytest.fixture(scope="module")
def campaigns(tmp_path_factory):
    """Two campaigns of one problem: random and grid over single_line."""
    root = tmp_path_factory.mktemp("campaigns")
    return [make_campaign(root / "random", "random", RANDOM),
            make_campaign(root / "grid", "grid", GRID)]
