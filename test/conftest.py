"""Shared test set-up: keep DDS on this machine, give tests the repository root."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from crossover_twin._blas import one_thread_unless_set

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
# one BLAS thread, as the crossover-twin command and the nodes use (crossover_twin/_blas.py)
one_thread_unless_set()

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return ROOT
