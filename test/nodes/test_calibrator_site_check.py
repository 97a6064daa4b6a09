"""The calibrator node refuses a bag (``bag`` parameter) laid out for another site; ``force_site``
overrides (io/site_check.py)."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

BAG = Path(__file__).resolve().parents[1] / "bad_inputs" / "calibrate_other_site_fingerprint" / "bag"


def _passages_taken(force: bool) -> int:
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from crossover_twin.nodes.calibrator import Calibrator

    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = Calibrator(
            context=ctx,
            parameter_overrides=[
                Parameter("bag", value=str(BAG)),
                Parameter("site", value="default"),
                Parameter("calibrate_every", value=0),
                Parameter("force_site", value=force),
            ],
        )
        n = len(node.results)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    return n


def test_another_sites_bag_is_refused_unless_forced() -> None:
    assert _passages_taken(force=False) == 0
    assert _passages_taken(force=True) >= 1
