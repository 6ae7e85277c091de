"""The Jazzy node life cycle, once: init, build, spin (or do a job), and always shut down."""
from __future__ import annotations

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor

from adverse_ros.errors import AdverseError


def run_node(factory, job=None, threads: int = 0, args=None) -> None:
    """Build the node with ``factory()``; then ``job(node)`` if given, else spin (on a
    multi-threaded executor when threads > 0). Exits 0, 130 on Ctrl-C, or 1 with one line
    for a core error (bad configuration, missing weights, ...)."""
    rclpy.init(args=args)
    node, code = None, 0
    try:
        node = factory()
        if job is not None:
            job(node)
        elif threads:
            executor = MultiThreadedExecutor(num_threads=threads)
            executor.add_node(node)
            executor.spin()
        else:
            rclpy.spin(node)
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
