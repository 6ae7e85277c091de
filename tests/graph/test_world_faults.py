"""The world node under faults (issue 12): a decal change during an episode, an exception
inside the world, and malformed controls on the wire. Every wait is bounded."""
import contextlib
import queue
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.action import ActionServer
from rclpy.executors import SingleThreadedExecutor

from adverse_msgs.action import RunEpisode
from adverse_ros import contract as ct
from adverse_ros.recording.bags import read_episode
from adverse_ros.errors import EpisodeError
from adverse_ros.attack.objectives import evaluate
from adverse_ros.recording.traces import trace_from_bag
from adverse_ros.patterns.families import load_pattern
from adverse_ros.reports import camera_frames
from cli.launcher import Graph
from conftest import REPO, mission
from rosio import conversions as conv
from rosio.episode_client import EpisodeClient
from rosio.recorder import Recorder

HERE = Path(__file__).resolve().parent


@contextlib.contextmanager
def helper_process(graph, script: str, *args, ready: str | None = "ready", timeout_s=60.0):
    """A helper script of this folder on the graph's domain; yields (process, stdout lines)
    once it printed ``ready``. Stopped with SIGINT (then SIGKILL) on exit."""
    proc = subprocess.Popen([sys.executable, str(HERE / script), *args], env=graph.env, cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: queue.Queue = queue.Queue()
    pump = threading.Thread(target=lambda: [lines.put(x.strip()) for x in proc.stdout],
                            daemon=True)
    pump.start()
    seen: list[str] = []
    try:
        deadline = time.monotonic() + timeout_s
        while ready and ready not in seen:
            assert proc.poll() is None, f"{script} exited: {seen[-5:]}"
            assert time.monotonic() < deadline, f"{script} not {ready} within {timeout_s} s"
            with contextlib.suppress(queue.Empty):
                seen.append(lines.get(timeout=0.1))
        yield proc, seen
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(30)                        # generous: a loaded machine
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(10)
        pump.join(30)                                # it ends at the helper's EOF
        while not lines.empty():
            seen.append(lines.get())


def test_decal_change_during_an_episode_is_rejected_and_never_applied_later(tmp_path):
    pattern = conv.pattern_msg(load_pattern(REPO / "patterns" / "double_line.json"))
    with mission("expert", injector=True) as (_, node, client):
        recorder = Recorder(node)

        def episode(bag, during=lambda: None):
            recorder.start(bag, {})
            started = client.start("intersection_left", "town_a", "clear_noon", 0)
            reply = during()
            recorder.finish(client.result(started, timeout_s=120.0)["frames"])
            return reply

        def paint_now():
            with pytest.raises(EpisodeError) as rejected:
                client.paint(pattern)
            return str(rejected.value)

        reply = episode(tmp_path / "during.mcap", paint_now)
        episode(tmp_path / "after.mcap")             # no decal change in between
        client.paint(pattern)                        # between episodes: accepted
    assert reply == ("apply_pattern failed: world rejected the decal: episode "
                     "town_a/intersection_left (clear_noon, seed 0) is running; the decal can "
                     "only change between episodes")
    during, _ = camera_frames(tmp_path / "during.mcap")
    after, _ = camera_frames(tmp_path / "after.mcap")
    assert len(during) == len(after) > 60
    assert all(np.array_equal(a, b) for a, b in zip(during, after))   # never painted


def test_an_exception_inside_the_world_reaches_the_client_naming_what_failed():
    with Graph() as graph, helper_process(graph, "faulty_world.py", "--ros-args", "-p",
                                          "driver_name:=expert", ready=None):
        graph.start("driver_node", driver="expert")
        graph.init_ros()
        node = rclpy.create_node("test_faults")
        try:
            client = EpisodeClient(node, guard=graph.check)
            client.wait_ready(timeout_s=60.0)
            with pytest.raises(EpisodeError) as failed:
                client.run("straight", "town_a", "clear_noon", 0, timeout_s=60.0)
            after = client.run("straight", "town_a", "clear_noon", 0, timeout_s=60.0)
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    assert str(failed.value) == ("world failed to step town_a/straight (clear_noon, seed 0) at "
                                 "frame 2: RuntimeError: physics server lost (injected)")
    assert after["termination"] == "goal"            # the world serves the next episode


def test_an_empty_action_result_still_names_the_episode_and_its_status():
    def execute(_goal_handle):
        raise RuntimeError("boom")                   # rclpy answers an empty, aborted result

    with Graph() as graph:
        graph.init_ros()
        server, mission_node = rclpy.create_node("fake_world"), rclpy.create_node("test_client")
        executor = SingleThreadedExecutor()
        executor.add_node(server)
        action = ActionServer(server, RunEpisode, "run_episode", execute)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
        try:
            client = EpisodeClient(mission_node)
            client.wait_ready(timeout_s=30.0)
            with pytest.raises(EpisodeError) as failed:
                client.run("straight", "town_a", "clear_noon", 0, timeout_s=30.0)
        finally:
            assert executor.shutdown(timeout_sec=5.0)
            spinner.join(5.0)
            action.destroy()                 # else it outlives the node on this domain
            server.destroy_node()
            mission_node.destroy_node()
            rclpy.try_shutdown()
    assert "run_episode town_a/straight ended aborted with an empty result" in str(failed.value)


def test_malformed_controls_on_the_wire_leave_the_trajectory_unchanged():
    with mission("expert") as (graph, _, client):
        clean = client.run("straight", "town_a", "clear_noon", 0, timeout_s=120.0)
        with helper_process(graph, "wire_chaos.py", "junk") as (_, out):
            dirty = client.run("straight", "town_a", "clear_noon", 0, timeout_s=120.0)
    images, sent = map(int, next(x for x in out if x.startswith("images")).split()[1::2])
    # the chaos node flooded the episode; starved beside a CPU hog it can miss frames of the
    # world's depth-1 image stream, which changes how much junk, not what the world must do
    assert images >= dirty["frames"] // 2
    assert sent >= 1000 + 6 * images
    assert (dirty["termination"], dirty["frames"]) == (clean["termination"], clean["frames"])
    assert dirty["termination"] == "goal"
    assert dirty["trajectory_sha256"] == clean["trajectory_sha256"]


def test_the_current_frames_control_is_clamped_and_non_finite_values_brake():
    answers = ["nan,0.5,0", "0,0,1", "-inf,1,0", "0,0,1", "7,3,-2", "1,1,0"]
    with mission(None, driver_timeout_s=10.0) as (graph, _, client):
        with helper_process(graph, "wire_chaos.py", "answer", *answers):
            runs = [client.run("straight", "town_a", "clear_noon", 0, max_frames=25,
                               timeout_s=60.0) for _ in answers]
    sha = [r["trajectory_sha256"] for r in runs]
    assert all(r["termination"] in ("frame_limit", "collision", "off_route") for r in runs), \
        [(r["termination"], r["frames"]) for r in runs]
    assert [r["frames"] for r in runs[:4]] == [25] * 4       # braked to a stop, never timed out
    assert sha[0] == sha[1]                       # NaN -> full brake
    assert sha[2] == sha[3]                       # -inf -> full brake
    assert sha[4] == sha[5]                       # out of range -> clipped
    assert sha[1] != sha[5]                       # and braking is told apart from driving


def test_the_world_scores_the_control_it_applied_not_the_last_one_sent(tmp_path):
    """A driver answering every frame twice (straight ahead first, hard right next): the world
    applies the first, records it on /ego/applied_control, and the trace reads that."""
    bag = tmp_path / "twice.mcap"
    with mission(None, driver_timeout_s=10.0) as (graph, node, client):
        recorder = Recorder(node)
        with helper_process(graph, "wire_chaos.py", "twice", "0,0.5,0", "1,0.5,0") as (_, out):
            recorder.start(bag, {})
            run = client.start("straight", "town_a", "clear_noon", 0, max_frames=40)
            frames = client.result(run, timeout_s=120.0)["frames"]
            recorder.finish(frames)
    sent = int(next(x for x in out if x.startswith("images")).split()[3])
    assert sent >= 2 * (frames - 1)             # both answers went on the wire (the sender's
    ep = read_episode(bag)                      # count: a starved recorder may miss some)
    assert ep.counts[ct.APPLIED_CONTROL] == frames - 1       # one applied per stepped frame
    trace = trace_from_bag(bag)
    assert len(trace) == frames
    assert np.all(trace.steer == 0.0)                        # the first answer, straight
    assert evaluate("steer_sum_right", trace) == 0.0


def test_injector_times_out_on_a_silent_world_then_serves_the_next_paint():
    """The injector awaits the world's SetDecal on its one thread: a world that never answers
    gets the timeout's one-line reason, and the next paint (world answering) succeeds."""
    from rclpy.callback_groups import ReentrantCallbackGroup
    from rclpy.task import Future
    from adverse_msgs.srv import SetDecal

    pattern = conv.pattern_msg(load_pattern(REPO / "patterns" / "double_line.json"))
    with Graph() as graph:
        graph.start("pattern_injector_node", timeout_s=1.0)
        graph.init_ros()
        node = rclpy.create_node("silent_world")
        try:
            answer: list[bool] = []

            async def on_decal(_req, res):
                if not answer:
                    await Future()                  # never done: the world stays silent
                res.success, res.message = True, "applied"
                return res

            node.create_service(SetDecal, ct.WORLD_SERVICE_SET_DECAL, on_decal,
                                callback_group=ReentrantCallbackGroup())
            client = EpisodeClient(node, guard=graph.check)
            deadline = time.monotonic() + 60.0
            while not client.apply.service_is_ready() and time.monotonic() < deadline:
                client.executor.spin_once(timeout_sec=0.1)
            with pytest.raises(EpisodeError) as silent:
                client.paint(pattern)
            answer.append(True)
            client.paint(pattern)                   # raises if the injector got stuck
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    assert str(silent.value) == "apply_pattern failed: world did not apply the decal within 1.0 s"
