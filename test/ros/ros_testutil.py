"""Helpers for the cross-process ROS tests: isolated DDS domain, processes in their own group.

Every process runs in a new session (its own process group) and is killed with its whole group
when the test ends, pass or fail. Each test run uses its own ROS_DOMAIN_ID on LOCALHOST
discovery, so parallel test runs on one machine do not see each other.
"""

from __future__ import annotations

import os
import queue
import random
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

HERE = Path(__file__).resolve().parent
PY = sys.executable


def ros_env(domain: int) -> dict[str, str]:
    env = dict(os.environ)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain),
               PYTHONUNBUFFERED="1", RCUTILS_LOGGING_BUFFERED_STREAM="0")
    env.pop("ROS_LOCALHOST_ONLY", None)
    # a profiles file an in-process test of this session pointed Fast DDS at (use_twin_dds_profile
    # writes os.environ) is not the child's choice: each child makes its own, as a user's would
    for var in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE"):
        env.pop(var, None)
    return env


def pick_domain() -> int:
    """A domain id for this test process (Fast DDS allows 0-232; keep to the usual 1-101)."""
    return random.Random(os.getpid() * 7919 + time.time_ns()).randint(11, 101)


class Proc:
    """A child process whose stdout lines are collected by a reader thread."""

    def __init__(self, args: list[str], env: dict[str, str], cwd: Path | None = None) -> None:
        self.args = args
        self.p = subprocess.Popen(args, env=env, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                  text=True, start_new_session=True)
        self.lines: list[str] = []
        self.err: list[str] = []
        self._q: queue.Queue[str] = queue.Queue()
        self._qerr: queue.Queue[str] = queue.Queue()
        threading.Thread(target=self._pump, args=(self.p.stdout, self._q, self.lines), daemon=True).start()
        threading.Thread(target=self._pump, args=(self.p.stderr, self._qerr, self.err), daemon=True).start()

    @staticmethod
    def _pump(stream, q, store) -> None:  # type: ignore[no-untyped-def]
        for line in stream:
            store.append(line.rstrip("\n"))
            if q is not None:
                q.put(line.rstrip("\n"))

    def wait_line(self, prefix: str, timeout: float, stderr: bool = False, contains: bool = False) -> str:
        """The next stdout (or stderr) line starting with (or containing) ``prefix``.

        AssertionError after ``timeout`` s or when the process exits first.
        """
        q = self._qerr if stderr else self._q
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"no line {prefix!r} from {self.args[1:]} in {timeout} s;\n{self.log()}")
            try:
                line = q.get(timeout=min(left, 0.2))
            except queue.Empty:
                if self.p.poll() is not None and q.empty():
                    time.sleep(0.1)
                    if q.empty():
                        raise AssertionError(
                            f"{self.args[1:]} exited ({self.p.returncode}) before {prefix!r};\n{self.log()}"
                        ) from None
                continue
            if (prefix in line) if contains else line.startswith(prefix):
                return line

    def signal(self, sig: int) -> None:
        if self.p.poll() is None:
            try:
                os.killpg(self.p.pid, sig)
            except ProcessLookupError:
                pass

    def wait(self, timeout: float) -> int:
        return self.p.wait(timeout=timeout)

    def kill(self) -> None:
        self.signal(signal.SIGKILL)
        try:
            self.p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            pass

    def log(self) -> str:
        return "stdout:\n" + "\n".join(self.lines[-30:]) + "\nstderr:\n" + "\n".join(self.err[-30:])


@contextmanager
def processes() -> Iterator[list[Proc]]:
    """Collects started processes; kills every process group on exit, pass or fail."""
    started: list[Proc] = []
    try:
        yield started
    finally:
        for p in started:
            p.kill()


def node_proc(name: str, params: Path, env: dict[str, str]) -> Proc:
    """One of our nodes as its own process, with a parameters file."""
    return Proc([PY, "-m", f"crossover_twin.nodes.{name}", "--ros-args", "--params-file", str(params)], env)


class GraphProbe:
    """This test process on the twin's graph: a node in its own rclpy context and executor.
    Subclasses add their subscriptions and publishers in ``__init__`` after ``super().__init__``."""

    def __init__(self, domain: int, name: str) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        from crossover_twin.nodes import conversions

        self.rclpy, self.cv = rclpy, conversions
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node(name, context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)

    def spin_until(self, cond, timeout: float, what: str, procs: list[Proc]) -> None:  # type: ignore[no-untyped-def]
        """Spin until ``cond()``; fail at once if one of ``procs`` died, or after ``timeout``."""
        end = time.monotonic() + timeout
        while not cond():
            for p in procs:
                assert p.p.poll() is None, f"{p.args[2]} died;\n{p.log()}"
            logs = "\n".join(p.log() for p in procs)
            assert time.monotonic() < end, f"timeout waiting for {what};\n{logs}"
            self.executor.spin_once(timeout_sec=0.1)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.ctx)
