"""Typed ROS parameters with descriptions, declared from one table per node."""
from __future__ import annotations

from rcl_interfaces.msg import ParameterDescriptor


def declare(node, table: dict[str, tuple]) -> dict:
    """table: name -> (default, description). The default's type is the parameter's type.
    Returns name -> value (after overrides from the command line)."""
    out = {}
    for name, (default, description) in table.items():
        node.declare_parameter(name, default, ParameterDescriptor(description=description))
        out[name] = node.get_parameter(name).value
    return out
