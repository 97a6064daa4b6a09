"""A node's parameters from its declarative spec (:data:`crossover_twin.io.twin_params.SCHEMA`).

Every node declares exactly the parameters of its spec, with the spec's defaults, and checks each
value against the spec's type and range: the same rule ``crossover-twin up`` applies to the
parameters file before any node starts, so the two never disagree. A bad value is the spec's
one-line ConfigError (the node exits with code 2, :func:`~crossover_twin.nodes.graph.spin_node`).
"""

from __future__ import annotations

from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

from crossover_twin.io.twin_params import SCHEMA, check_value


def declare_spec(node: Node, name: str) -> dict[str, Any]:
    """Declare node ``name``'s parameters on ``node`` and return their checked values
    (floats as float, even when the parameters file wrote an integer)."""
    values: dict[str, Any] = {}
    for pname, p in SCHEMA[name].items():
        # dynamic typing: `rest_s: 3` in a params file is a float parameter all the same
        v = node.declare_parameter(pname, p.default, ParameterDescriptor(dynamic_typing=True)).value
        check_value(name, pname, v, p, "its ROS parameters")
        values[pname] = float(v) if p.kind == "float" else (list(v) if p.kind == "str_list" else v)
    return values
