"""The tf tree through a real graph (world, expert driver, recorder): a bag holds /tf every
frame and /tf_static once, and the route projected through them with the CameraInfo's K
lands where the project's camera model puts it."""
from __future__ import annotations

import numpy as np
import pytest

from adverse_ros import contract as ct
from adverse_ros.recording.bags import read_episode
from adverse_ros.whitebox.projection import apply, camera_from_info, ground_to_image
from adverse_ros.world.camera import BASE_FRAME, CAMERA_FRAME, MAP_FRAME, OPTICAL_FRAME
from conftest import mission
from rosio import conversions as conv
from rosio.recorder import Recorder
from rosio.topics import TF, TF_STATIC

FRAMES = 20
TOL_PX = 2.0


def stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("tf") / "ep.mcap"
    with mission("expert") as (_, node, client):
        recorder = Recorder(node)
        recorder.start(path, {"episode": 0})
        summary = client.run("right_turn", "town_a", "clear_noon", 0, max_frames=FRAMES,
                             timeout_s=120.0)
        recorder.finish(summary["frames"])
    by_topic: dict[str, list] = {}
    for topic, _, _, msg in read_episode(path).decoded([TF, TF_STATIC, ct.CAMERA_INFO,
                                                        ct.IMAGE, ct.ROUTE, ct.ODOM,
                                                        ct.PATCH_MARKER]):
        by_topic.setdefault(topic, []).append(msg)
    return by_topic, summary["frames"]


def test_tf_every_frame_and_the_static_chain_once(bag):
    msgs, frames = bag
    tfs = [t for m in msgs[TF] for t in m.transforms]
    assert len(tfs) == frames
    assert {(t.header.frame_id, t.child_frame_id) for t in tfs} == {(MAP_FRAME, BASE_FRAME)}
    assert sorted(map(stamp, tfs)) == sorted(map(stamp, msgs[ct.ODOM]))
    (static,) = msgs[TF_STATIC]
    assert [(t.header.frame_id, t.child_frame_id) for t in static.transforms] == [
        (BASE_FRAME, CAMERA_FRAME), (CAMERA_FRAME, OPTICAL_FRAME)]
    assert {m.header.frame_id for m in msgs[ct.IMAGE] + msgs[ct.CAMERA_INFO]} == {OPTICAL_FRAME}


def test_route_projected_through_the_bags_tf_tree_matches_the_camera_model(bag):
    msgs, _ = bag
    (static,) = msgs[TF_STATIC]
    base_from_optical = np.eye(4)
    for t in static.transforms:                        # base_link -> camera_link -> optical
        base_from_optical = base_from_optical @ conv.transform_matrix(t)
    info = msgs[ct.CAMERA_INFO][0]
    k = np.array(info.k).reshape(3, 3)
    camera = camera_from_info(info.width, info.height, info.k)
    (route,) = msgs[ct.ROUTE]
    xy = np.array([[p.pose.position.x, p.pose.position.y] for p in route.poses])
    ground = np.column_stack([xy, np.zeros(len(xy)), np.ones(len(xy))])
    odom = {stamp(m): m for m in msgs[ct.ODOM]}
    compared = 0
    for m in msgs[TF]:
        (t,) = m.transforms
        optical = ground @ np.linalg.inv(conv.transform_matrix(t) @ base_from_optical).T
        uvw = optical[:, :3] @ k.T
        ahead = optical[:, 2] > 1.0
        uv = uvw[:, :2] / uvw[:, 2:]
        inside = ahead & np.all((uv >= 0) & (uv < [info.width, info.height]), axis=1)
        pose = conv.odom_pose(odom[stamp(t)])[:3]      # the camera model's own pose input
        model, w = apply(ground_to_image(camera, pose), xy)
        assert np.all(w[inside] > 0)
        err = np.abs(uv[inside] - model[inside]).max(initial=0.0)
        assert err <= TOL_PX, (stamp(t), err)
        compared += int(inside.sum())
    assert compared >= 10 * len(msgs[TF])              # the route is in view every frame


def test_the_patch_marker_is_the_episodes_attack_region_in_the_map_frame(bag):
    from visualization_msgs.msg import Marker
    from adverse_ros.world.scenarios import DECAL_SIZE_M
    from adverse_ros.world.towns import load_town

    msgs, _ = bag
    (marker,) = msgs[ct.PATCH_MARKER]
    region = load_town("town_a").region("right_turn", "", DECAL_SIZE_M)
    assert (marker.header.frame_id, marker.type, marker.action) == (MAP_FRAME, Marker.CUBE,
                                                                   Marker.ADD)
    assert stamp(marker) == stamp(msgs[ct.ROUTE][0])               # the episode's start
    p, q = marker.pose.position, marker.pose.orientation
    assert (p.x, p.y) == pytest.approx((region.x, region.y), abs=1e-9)
    assert 2 * np.arctan2(q.z, q.w) == pytest.approx(region.yaw, abs=1e-9)
    assert (marker.scale.x, marker.scale.y) == pytest.approx((region.size_m,) * 2)
