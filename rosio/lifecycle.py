"""The Jazzy node life cycle, once: init, build, spin (or do a job), and always shut down;
and the one executor a mission node is spun with."""
from __future__ import annotations

import signal

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from adverse_ros.errors import AdverseError

WAKE_S = 0.1      # [s] the longest a stop request waits for a spinning node to see it


def run_node(factory, job=None, args=None) -> None:
    """Build the node with ``factory()``; then ``job(node)`` if given, else spin it on a
    single-threaded executor (a node that waits inside a callback awaits: the
    multi-threaded executor's wake-ups cost milliseconds of CPU a message). Exits 0, 130 on
    Ctrl-C, or 1 with one line for a core error (bad configuration, missing weights, ...).
    (rclpy 7.1.6's experimental EventsExecutor is not offered: measured here, it never
    answered a RunEpisode goal, and a driver node on it answered no frame at 100 % CPU.)
    A spinning node stops on SIGINT or SIGTERM by its own handlers, which only note the
    request, seen within WAKE_S: rclpy's shut the context down from a thread of theirs, and
    an executor that had just gone back to an unbounded wait then never woke (a driver node
    hung on 2 of 40 SIGTERMs, measured)."""
    stop: list[int] = []
    if job is None:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda signum, _frame: stop.append(signum))
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    else:
        rclpy.init(args=args)
    node, code = None, 0
    try:
        node = factory()
        if job is not None:
            job(node)
        else:
            executor = SingleThreadedExecutor()
            executor.add_node(node)
            while not stop:
                executor.spin_once(timeout_sec=WAKE_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 130 if job is not None else 0
    except AdverseError as exc:
        name = node.get_name() if node is not None else getattr(factory, "__name__", "node")
        print(f"{name}: error: {exc}", flush=True)
        code = 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    raise SystemExit(code)


def node_executor(node) -> SingleThreadedExecutor:
    """The executor that spins a mission node from its own thread: the node's executor if it
    has one, else a single-threaded one made now and kept (``rclpy.spin_once(node)`` adds and
    removes the node on every call). Hold the returned object: the node keeps only a weak
    reference."""
    executor = node.executor
    if executor is None:
        executor = SingleThreadedExecutor(context=node.context)
        executor.add_node(node)
    return executor
