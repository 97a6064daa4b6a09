"""``Excitation.at``: η by linear interpolation of the table, 0 outside it, for many positions.

The oracle is numpy's own linear interpolation of the same table (``np.interp``) on a weld dip
and the S&C trajectories' shape, at positions between grid points, on them, and outside the
table on both ends.
"""

from __future__ import annotations

import numpy as np

from crossover_twin.core.excitation import site_excitation


def test_at_interpolates_the_table_linearly_and_is_zero_outside() -> None:
    exc = site_excitation(-5.0, 15.0, welds=((1, 4.0, 1e-3, 0.3), (0, 9.0, 0.5e-3, 0.4)))
    rng = np.random.default_rng(3)
    inside = np.sort(rng.uniform(exc.x[1], exc.x[-2], 5000))
    on_grid = exc.x[1:-1:37]
    outside = np.array([-20.0, exc.x[0] - 1e-3, exc.x[-1] + 1e-3, 40.0])
    for side in (0, 1):
        row = exc.eta[side]
        assert np.abs(row).max() > 0.4e-3  # each rail carries a dip, so the check is not on zeros
        np.testing.assert_allclose(exc.at(inside, side), np.interp(inside, exc.x, row), rtol=0, atol=1e-15)
        np.testing.assert_allclose(exc.at(on_grid, side), np.interp(on_grid, exc.x, row), rtol=0, atol=1e-15)
        assert np.array_equal(exc.at(outside, side), np.zeros(outside.size))
        one = exc.at(float(inside[100]), side)
        assert one.shape == (1,) and one[0] == exc.at(inside, side)[100]
