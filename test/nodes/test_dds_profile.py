"""config/fastdds.xml: found, parsed by the Fast DDS of the ROS wheels, and never forced over a
profile the user named."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from crossover_twin.io.paths import config_dir
from crossover_twin.nodes.graph import DDS_PROFILE_VARS, use_twin_dds_profile


def test_profile_is_used_unless_the_environment_names_one() -> None:
    env: dict[str, str] = {}
    assert use_twin_dds_profile(env) == str(config_dir() / "fastdds.xml")
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(config_dir() / "fastdds.xml")
    # on LOCALHOST the loopback profile, and rmw's own LOCALHOST handling (sockets on every
    # interface) is not used: the profile keeps SUBNET discovery on the loopback interface
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    assert use_twin_dds_profile(env) == str(config_dir() / "fastdds_localhost.xml")
    assert env == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
                   "FASTRTPS_DEFAULT_PROFILES_FILE": str(config_dir() / "fastdds_localhost.xml")}
    text = (config_dir() / "fastdds_localhost.xml").read_text(encoding="utf-8")
    assert "<address>127.0.0.1</address>" in text and "<useBuiltinTransports>false" in text
    for var in DDS_PROFILE_VARS:
        mine = {var: "/site/own_profiles.xml"}
        assert use_twin_dds_profile(mine) is None
        assert mine == {var: "/site/own_profiles.xml"}


@pytest.mark.ros
def test_fast_dds_parses_the_profile() -> None:
    env = {k: v for k, v in os.environ.items() if k not in DDS_PROFILE_VARS}
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    code = ("from crossover_twin.nodes.graph import use_twin_dds_profile; import rclpy; "
            "print(use_twin_dds_profile()); rclpy.init(); n = rclpy.create_node('profile_check'); "
            "n.create_publisher(__import__('std_msgs.msg').msg.String, '/profile_check', 1); "
            "n.destroy_node(); rclpy.shutdown(); print('OK')")
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.split()[-1] == "OK", r.stderr
    assert r.stdout.split()[0].endswith("fastdds_localhost.xml")
    # a broken profile makes Fast DDS print XMLPARSER errors (and fall back to its defaults)
    assert "XMLPARSER" not in r.stderr and "Error" not in r.stderr, r.stderr
