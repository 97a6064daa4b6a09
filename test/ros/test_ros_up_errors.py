"""Errors a user of ``crossover-twin up`` sees: one line, at once, and the right exit code.

* bad ``--consist``, ``--crop``, ``--site`` and params values are refused before any node starts;
* a node's own check of its parameters is the launcher's (one spec): the same line;
* a configuration error inside a node (exit code 2) is not retried: ``up`` prints the node's
  one-line reason and exits 2, and the node's log is kept in the run directory.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from ros_testutil import PY, pick_domain, ros_env

pytestmark = pytest.mark.ros


def _up(args: list[str], env: dict[str, str], timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([PY, "-m", "crossover_twin.cli.main", "up", *args], env=env, capture_output=True,
                          text=True, timeout=timeout, start_new_session=True)


@pytest.mark.parametrize(("args", "needle"), [
    (["--consist", "nope"], "--consist: config/vehicles.yaml: consist = 'nope' is not allowed"),
    (["--crop", "500:600"], "--crop: crop_x0_m..crop_x1_m = 500.0..600.0 m keeps no bearer of 'plain'"),
    (["--crop", ""], "--crop = '' is not allowed"),
    (["--site", "atlantis"], "'atlantis' is not allowed"),
    (["--calibration-timeout", "0"], "--calibration-timeout = 0.0 is not allowed"),
])
def test_bad_options_refused_before_any_node_starts(tmp_path: Path, args: list[str], needle: str) -> None:
    r = _up(["--passages", "1", "--run-dir", str(tmp_path / "run"), *args], ros_env(pick_domain()), 60)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "up: started" not in r.stdout
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], r.stderr


def test_params_value_out_of_the_node_range_is_refused_by_launcher_and_node(tmp_path: Path) -> None:
    params = tmp_path / "twin.yaml"
    params.write_text("/track_simulator:\n  ros__parameters:\n    site: plain\n"
                      "    record_interval_s: 0.002\n", encoding="utf-8")
    env = ros_env(pick_domain())
    r = _up(["--params", str(params), "--passages", "1"], env, 60)
    assert r.returncode == 2 and "up: started" not in r.stdout, r.stdout + r.stderr
    want = "track_simulator.record_interval_s = 0.002 is not allowed (allowed: a number > 0 and ≤ 0.00125 s)"
    assert want in r.stderr, r.stderr
    # the node, given the same value directly, refuses it with the same rule
    n = subprocess.run([PY, "-m", "crossover_twin.nodes.track_simulator", "--ros-args", "-p", "site:=plain",
                        "-p", "record_interval_s:=0.002"], env=env, capture_output=True, text=True,
                       timeout=120, start_new_session=True)
    assert n.returncode == 2 and want in n.stderr and "Traceback" not in n.stderr, n.stderr


def test_node_config_error_is_not_retried_and_its_reason_shown(tmp_path: Path) -> None:
    sensors = tmp_path / "sensors.yaml"
    sensors.write_text("format: crossover_twin/sensors\nversion: 1\nsensors: 7\n", encoding="utf-8")
    params = tmp_path / "twin.yaml"
    params.write_text(
        "/bearer_sensors:\n  ros__parameters:\n    site: plain\n    crop_x0_m: -0.1\n    crop_x1_m: 18.9\n"
        f"    sensors_file: {sensors}\n"
        "/launcher:\n  ros__parameters:\n    restart: on-failure\n    max_restarts: 5\n    backoff_s: 0.2\n",
        encoding="utf-8")
    run = tmp_path / "run"
    r = _up(["--params", str(params), "--passages", "1", "--run-dir", str(run), "--timeout", "120"],
            ros_env(pick_domain()), 300)
    out = r.stdout
    assert r.returncode == 2, out + r.stderr
    assert "up: node bearer_sensors (pid" in out and "died: exit code 2" in out, out
    reason = next(line for line in out.splitlines() if line.startswith("up: bearer_sensors: error: "))
    assert str(sensors) in reason, out
    assert "up: bearer_sensors: a configuration error is not retried: shutting down" in out
    assert "up: restarting" not in out and "up: restarted" not in out
    assert out.strip().splitlines()[-1].startswith("up: failed: node bearer_sensors (pid"), out
    log = run / "logs" / "bearer_sensors.log"
    assert log.is_file() and reason.removeprefix("up: ") in log.read_text(encoding="utf-8")
