"""The shipped Foxglove layout is the one rosio/foxglove_layout.py builds with foxglove-sdk's
layout types, and it names only topics the graph publishes."""
import json
from pathlib import Path

import numpy as np

from rosio.foxglove_layout import LAYOUT_FILE, layout_json, topics_named
from rosio.topics import RECORDED

REPO = Path(__file__).resolve().parents[1]


def panels(node) -> list[dict]:
    if node.get("type") == "panel":
        return [node]
    return [p for item in node.get("items", []) for p in panels(item["content"])]


def test_the_shipped_layout_is_the_built_one():
    assert LAYOUT_FILE.read_text() == layout_json(), "run: .venv/bin/python -m rosio.foxglove_layout"


def test_it_names_only_topics_the_graph_publishes():
    text = LAYOUT_FILE.read_text()
    named = topics_named(text)
    assert {"/ego/camera/image_raw", "/ego/applied_control", "/ego/route", "/ego/odom"} <= named
    assert named <= set(RECORDED), named - set(RECORDED)
    kinds = [p["panelType"] for p in panels(json.loads(text)["content"])]
    assert sorted(kinds) == ["Image", "Plot", "RawMessages", "ThreeDee"]


def test_topics_named_reads_message_paths():
    assert topics_named('{"value": "/ego/control.steer", "x": "/a/b"}') == {"/ego/control", "/a/b"}


def test_the_preview_draws_the_panels_of_a_recorded_bag(tmp_path):
    from PIL import Image

    from rosio.foxglove_layout import preview

    out = preview(REPO / "bags" / "sample_attack.mcap", tmp_path / "preview.png")
    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape[0] > 400 and img.shape[1] > 800
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 1000        # a camera frame is in it
