"""The Foxglove layout shipped in docs/foxglove_layout.json, built with foxglove-sdk's own
layout types (foxglove.layouts), so that its fields are the ones Foxglove reads.

Left: the driver's camera (with its CameraInfo) over the steering the world applied beside
the one the driver sent. Right: a top-down 3D view in the map frame (tf, the route, the car's
odometry, the attack patch as a marker) over the infractions.

    .venv/bin/python -m rosio.foxglove_layout     # rewrites docs/foxglove_layout.json
    .venv/bin/python -m rosio.foxglove_layout --preview BAG   # and docs/foxglove_layout.png

The preview draws what the four panels show for one recorded bag, with matplotlib in the
layout's arrangement: Foxglove itself does not run here, so it is not a screenshot of it.
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import foxglove.layouts as fl

from adverse_ros import contract as ct

LAYOUT_FILE = Path(__file__).resolve().parents[1] / "docs" / "foxglove_layout.json"
PREVIEW_FILE = LAYOUT_FILE.with_suffix(".png")


def layout() -> fl.Layout:
    camera = fl.ImagePanel(title="camera", config=fl.ImageConfig(image_mode=fl.ImageModeConfig(
        image_topic=ct.IMAGE, calibration_topic=ct.CAMERA_INFO)))
    steering = fl.PlotPanel(title="steering: applied by the world, sent by the driver",
                            config=fl.PlotConfig(paths=[
                                fl.PlotSeries(value=f"{ct.APPLIED_CONTROL}.steer", label="applied"),
                                fl.PlotSeries(value=f"{ct.CONTROL}.steer", label="driver",
                                              line_style="dashed")]))
    top_down = fl.ThreeDeePanel(title="map: route, odometry, attack patch", config=fl.ThreeDeeConfig(
        follow_tf="base_link", fixed_frame="map", follow_mode="follow-position",
        camera_state=fl.ThreeDeeCameraState(perspective=False, distance=60.0),
        topics={ct.ROUTE: fl.BaseRendererPosesTopicSettings(visible=True, type="line", line_width=0.3),
                ct.ODOM: fl.BaseRendererPoseTopicSettings(visible=True, type="arrow"),
                ct.PATCH_MARKER: fl.BaseRendererRosMarkerTopicSettings(visible=True)}))
    infractions = fl.RawMessagesPanel(title="infractions",
                                      config=fl.RawMessagesConfig(topic_path=ct.INFRACTIONS))

    def column(top, bottom, share: float) -> fl.SplitContainer:
        return fl.SplitContainer(direction="column", items=[
            fl.SplitItem(proportion=share, content=top), fl.SplitItem(proportion=1, content=bottom)])
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(content=column(camera, steering, 1.4)),
        fl.SplitItem(content=column(top_down, infractions, 2.0))]))


def layout_json() -> str:
    return json.dumps(json.loads(layout().to_json()), indent=1) + "\n"


def topics_named(text: str) -> set[str]:
    """The topics a layout's JSON names (a path's topic is before its first '.')."""
    return {m.split(".")[0] for m in re.findall(r'"(/[A-Za-z0-9_/]+(?:\.[A-Za-z0-9_.]+)?)"', text)}


def preview(bag: Path, out: Path = PREVIEW_FILE) -> Path:
    """PNG of the layout's panels for ``bag``: the camera at the middle of the frames with
    the patch in view, applied and sent steering, the map (roads, /ego/route, /ego/odom, the
    /attack/patch_marker square), and that frame's /ego/infractions."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from visualization_msgs.msg import Marker

    from adverse_ros.recording.bags import read_episode
    from adverse_ros.reports.views import camera_frames, draw_roads
    from adverse_ros.world.scenarios import AttackRegion

    ep = read_episode(bag)
    msgs: dict[str, list] = {}
    for topic, _, _, msg in ep.decoded([ct.ROUTE, ct.ODOM, ct.CONTROL, ct.APPLIED_CONTROL,
                                        ct.INFRACTIONS, ct.PATCH_MARKER]):
        msgs.setdefault(topic, []).append(msg)
    frames, in_view = camera_frames(bag)
    seen = [i for i, v in enumerate(in_view) if v] or [len(frames) // 2]
    k = seen[len(seen) // 2]
    t = lambda m: m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec  # noqa: E731
    t0 = t(msgs[ct.ODOM][0])

    fig = plt.figure(figsize=(12, 6.4))
    grid = fig.add_gridspec(2, 2, width_ratios=[1, 1], height_ratios=[1.4, 1])
    cam, steer = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[1, 0])
    top, text = fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, 1])
    cam.imshow(frames[k])
    cam.set_title(f"camera: {ct.IMAGE} (frame {k})", fontsize=9)
    cam.axis("off")
    for topic, label, style in ((ct.APPLIED_CONTROL, "applied", "-"), (ct.CONTROL, "driver", "--")):
        rows = msgs.get(topic, [])
        steer.plot([t(m) - t0 for m in rows], [m.steer for m in rows], style, label=label)
    steer.axvline(t(msgs[ct.ODOM][k]) - t0, color="0.6", lw=0.8)
    steer.set_title("steering: applied by the world, sent by the driver", fontsize=9)
    steer.set_xlabel("sim time [s]")
    steer.legend(fontsize=8)
    draw_roads(top, ep.metadata.get("town", "town_a"))
    route = np.array([(p.pose.position.x, p.pose.position.y) for p in msgs[ct.ROUTE][0].poses])
    odom = np.array([(m.pose.pose.position.x, m.pose.pose.position.y) for m in msgs[ct.ODOM]])
    top.plot(route[:, 0], route[:, 1], color="tab:green", lw=2, alpha=0.6, label=ct.ROUTE)
    top.plot(odom[:, 0], odom[:, 1], color="tab:blue", lw=2, label=ct.ODOM)
    top.plot(*odom[k], "o", color="tab:blue")
    for m in msgs.get(ct.PATCH_MARKER, []):
        if m.type != Marker.CUBE:                          # DELETEALL: no patch this episode
            continue
        region = AttackRegion(m.pose.position.x, m.pose.position.y,
                              2 * np.arctan2(m.pose.orientation.z, m.pose.orientation.w), m.scale.x)
        sq = np.vstack([region.corners(), region.corners()[:1]])
        top.fill(sq[:, 0], sq[:, 1], color=(m.color.r, m.color.g, m.color.b), alpha=m.color.a,
                 label=ct.PATCH_MARKER)
    both = np.vstack([route, odom])
    top.set_xlim(both[:, 0].min() - 10, both[:, 0].max() + 10)
    top.set_ylim(both[:, 1].min() - 10, both[:, 1].max() + 10)
    top.set_aspect("equal")
    top.set_title("map (fixed frame map, following base_link)", fontsize=9)
    top.legend(fontsize=7, loc="best")
    inf = msgs[ct.INFRACTIONS][k]
    text.axis("off")
    text.set_title(f"infractions: {ct.INFRACTIONS}", fontsize=9)
    text.text(0.02, 0.95, "\n".join(f"{f}: {getattr(inf, f)}" for f in (
        "opposite_lane", "offroad", "collision_intensity", "collision_with",
        "attack_region_in_view")), family="monospace", fontsize=9, va="top")
    fig.suptitle(f"what the panels of docs/foxglove_layout.json show for {bag.name} (drawn "
                 "with matplotlib; not a Foxglove screenshot)", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


if __name__ == "__main__":
    import sys

    LAYOUT_FILE.write_text(layout_json())
    print(f"wrote {LAYOUT_FILE}")
    if sys.argv[1:2] == ["--preview"]:
        print(f"wrote {preview(Path(sys.argv[2]))}")
