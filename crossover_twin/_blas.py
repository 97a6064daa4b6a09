"""One BLAS/OpenMP thread for our processes, unless the environment chose otherwise.

Called by every entry point (the ``crossover-twin`` command, the node processes, the
benchmarks, the test suite) before numpy is imported. The library itself never calls it on
import: a user's notebook keeps its own thread settings.

Why (measured on the 2-core machine, docs/decisions.md): the SVD of the
845 x 306 calibration Jacobian took 35 ms with one thread against 330 ms with two; a banded
Cholesky 2 ms against 85 ms; none of our sizes was slower with one thread, and the nodes share
the cores with each other.
"""

import os

THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def one_thread_unless_set() -> None:
    """Set each of THREAD_VARIABLES to 1 where the environment does not name it."""
    for var in THREAD_VARIABLES:
        os.environ.setdefault(var, "1")
