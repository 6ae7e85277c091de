"""Bad input to run_graph.py, tried as a new user would: every one ends in one line on
stderr and a non-zero status, and none is reported as an internal error (each of these
was a traceback or a second line before). main() runs in this process; the time guard
bounds each test."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from fuzz_inputs import cli_case

pytestmark = pytest.mark.usefixtures("time_guard")
REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "bags" / "sample_baseline.mcap"

PATTERN_FILES = {
    "family_list": (json.dumps({"family": ["x"]}), "unknown pattern family ['x']"),
    "string_parameter": (json.dumps({"family": "single_line", "parameters": ["abc", 5]}),
                         "single_line position='abc' is not a number"),
    "numeric_string": (json.dumps({"family": "single_line", "parameters": ["10", 5]}),
                       "single_line position='10' is not a number"),
    "not_utf8": (b"\xff\xfe{\x00", "not UTF-8 text"),
    "deep": ("[" * 100_000 + "]" * 100_000, "unreadable JSON"),
    "huge_number": ('{"family": "single_line", "parameters": [' + "9" * 5000 + ", 1]}",
                    "unreadable JSON"),
    "too_many_lines": (json.dumps({"family": "n_lines", "parameters": [1.0] * 6000}),
                       "a pattern has at most 64 lines"),
}


def _one_line(code: int, err: str, needle: str) -> None:
    assert code != 0, err
    assert len(err.strip().splitlines()) == 1, err
    assert needle in err and "internal error" not in err, err


@pytest.mark.parametrize("name", list(PATTERN_FILES))
def test_a_bad_pattern_file_is_one_line(name, tmp_path):
    text, needle = PATTERN_FILES[name]
    path = tmp_path / f"{name}.json"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    code, err = cli_case(["paint", "--pattern", str(path), "--out", str(tmp_path / "v.png")])
    _one_line(code, err, needle)
    assert code == 1 and str(path) in err


def test_a_folder_given_as_the_pattern_file_is_one_line(tmp_path):
    code, err = cli_case(["paint", "--pattern", str(tmp_path)])
    _one_line(code, err, "cannot read pattern file")


def test_an_unwritable_output_names_the_path(tmp_path):
    code, err = cli_case(["redrive", str(SAMPLE), "--driver", "expert", "--out",
                          "/dev/null/view.png"])
    _one_line(code, err, "/dev/null")


def test_an_unknown_topic_fails_before_the_graph_starts():
    code, err = cli_case(["replay", str(SAMPLE), "--topics", "/nope"])
    _one_line(code, err, "topic /nope is in no bag")
    assert "ROS_DOMAIN_ID" not in err                  # no graph was started


@pytest.mark.parametrize("value", ["abc", "-1", "300"])
def test_a_bad_ros_domain_id_is_one_line(value, monkeypatch):
    monkeypatch.setenv("ROS_DOMAIN_ID", value)
    code, err = cli_case(["replay", str(SAMPLE), "--max"])
    _one_line(code, err, f"ROS_DOMAIN_ID={value!r} must be an integer in 0..232")


def test_a_cell_the_samplers_study_has_not_is_one_line(tmp_path):
    code, err = cli_case(["study", "samplers", "--sections", "fig6", "--out", str(tmp_path)])
    _one_line(code, err, "unknown cell 'fig6'; valid cells: right_turn, left_turn")
    assert not (tmp_path / "manifest.json").exists()


@pytest.mark.parametrize("towns,message", [
    ("town01,town_c", "unknown town 'town_c'; valid towns: carla_town01, town01, town02, town_a, town_b"),
    ("town01", "towns must be two different towns (training, test), got ['town01']")])
def test_a_study_with_towns_it_cannot_use_is_one_line(tmp_path, towns, message):
    code, err = cli_case(["study", "paper", "--towns", towns, "--out", str(tmp_path)])
    _one_line(code, err, message)
    assert not (tmp_path / "manifest.json").exists()


@pytest.mark.parametrize("command", [["study", "paper", "--sections", "fig6", "--drivers",
                                      "expert", "--scale", "0.02"],
                                     ["attack", "--driver", "expert", "--budget", "2"]])
def test_a_ray_address_where_nothing_answers_is_one_line(tmp_path, command):
    import socket
    with socket.socket() as s:                       # a port no one listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    code, err = cli_case([*command, "--ray", f"127.0.0.1:{port}", "--out", str(tmp_path / "o")])
    # the run's banner may come first; the error is one line, and the last
    assert code != 0 and "Traceback" not in err and "internal error" not in err, err
    last = err.strip().splitlines()[-1]
    assert f"cannot join the Ray cluster at '127.0.0.1:{port}': nothing answers" in last, err
