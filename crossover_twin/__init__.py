"""crossover_twin: a digital twin of a railway crossover (switches and crossings).

Layout of the package (the folders are the architecture):

* ``core/``     physics only (numpy, scipy, numba): no ROS, no files, no sockets.
* ``io/``       configuration files, degradation files, bags, CSV imports.
* ``nodes/``    thin rclpy nodes around the core, one per module.
* ``cli/``      the ``crossover-twin`` command and its subcommands.
* ``analysis/`` reports, plots, validation and bag analysis.

Conventions used everywhere inside the code: SI units (N, m, s, kg, rad); vertical
displacement is positive *downwards* (a loaded rail has w > 0); x runs along the Down line
in the direction of travel; lateral offsets y are measured from the Down-line centreline,
positive towards the 6ft (towards the Up line). kN/mm per sleeper end appears only at the
edges (config files, reports, CLI output).
"""

__version__ = "0.10.0"
