"""The Foxglove layout shipped in docs/foxglove_layout.json, built with foxglove-sdk's own
layout types (foxglove.layouts), so that its fields are the ones Foxglove reads.

Left: the driver's camera (with its CameraInfo) over the steering the world applied beside
the one the driver sent. Right: a top-down 3D view in the map frame (tf, the route, the car's
odometry, the attack patch as a marker) over the infractions.

    .venv/bin/python -m rosio.foxglove_layout     # rewrites docs/foxglove_layout.json
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import foxglove.layouts as fl

from adverse_ros import contract as ct

LAYOUT_FILE = Path(__file__).resolve().parents[1] / "docs" / "foxglove_layout.json"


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


if __name__ == "__main__":
    LAYOUT_FILE.write_text(layout_json())
    print(f"wrote {LAYOUT_FILE}")
