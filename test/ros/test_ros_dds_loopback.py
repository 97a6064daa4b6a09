"""With DDS discovery LOCALHOST, no process of the graph listens on an address other than loopback.

``crossover-twin up`` (the default graph, no passages) runs until its graph is matched; then
``ss`` lists every UDP and TCP socket of the launcher and of each node process. Every local
address must be 127.0.0.1, or the discovery multicast group 239.255.0.1 (joined through the
loopback-only transport of config/fastdds_localhost.xml). Without that profile the same graph
binds 0.0.0.0 and the machine's interface.
"""

from __future__ import annotations

import re
import shutil
import signal
import subprocess
from pathlib import Path

import pytest
from ros_testutil import PY, Proc, pick_domain, processes, ros_env

pytestmark = pytest.mark.ros

ALLOWED = {"127.0.0.1", "239.255.0.1"}


def _sockets(pids: set[int]) -> list[tuple[int, str]]:
    """(pid, local address) of every UDP socket and listening TCP socket of ``pids``."""
    out = []
    for args in (["-uanpH"], ["-ltnpH"]):
        r = subprocess.run(["ss", *args], capture_output=True, text=True, timeout=30)
        assert r.returncode == 0, r.stderr
        for line in r.stdout.splitlines():
            cols = line.split()
            owners = {int(p) for p in re.findall(r"pid=(\d+),", line)}
            for pid in owners & pids:
                out.append((pid, cols[3].rsplit(":", 1)[0].strip("[]")))
    return out


@pytest.mark.skipif(shutil.which("ss") is None, reason="needs ss (iproute2)")
def test_graph_listens_on_loopback_only(tmp_path: Path) -> None:
    env = ros_env(pick_domain())  # LOCALHOST
    with processes() as procs:
        up = Proc([PY, "-m", "crossover_twin.cli.main", "up", "--run-dir", str(tmp_path / "run"),
                   "--timeout", "120", "--stop-timeout", "5"], env)
        procs.append(up)
        started = up.wait_line("up: started", timeout=60)
        pids = {int(p) for p in re.findall(r"\(pid (\d+)\)", started)} | {up.p.pid}
        assert len(pids) == 5, started
        profile = next(line for line in up.lines if line.startswith("up: Fast DDS profile"))
        assert "fastdds_localhost.xml" in profile and "127.0.0.1 only" in profile, profile
        up.wait_line("up: graph matched", timeout=120)
        socks = _sockets(pids)
        assert {p for p, _ in socks} == pids, (socks, pids)  # every process has its DDS sockets
        bad = [(p, a) for p, a in socks if a not in ALLOWED]
        assert not bad, f"listening beyond loopback: {bad}"
        up.signal(signal.SIGINT)
        assert up.wait(timeout=60) == 0, up.log()
