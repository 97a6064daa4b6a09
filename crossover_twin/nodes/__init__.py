"""Thin rclpy nodes around the core: parameters, message conversions, one call into core.

Importing this package (every node's console script does, before numpy) sets one BLAS/OpenMP
thread unless the environment chose otherwise, as the ``crossover-twin`` command does (see
crossover_twin/cli/main.py): the calibrator's small dense solves are slower with more threads
on a shared 2-core machine, and the nodes share the cores with each other.
"""

from crossover_twin._blas import one_thread_unless_set as _one_thread_unless_set

_one_thread_unless_set()
