"""vehicle_contact's site inputs (no ROS graph): the layout whose running-rail sections its
equivalent track takes, and the S&C excitation — the same the fused passage and ``cosimulate``
use, so the node graph's split passage is the one test_cosim_sandc.py checks against the fused
solver."""

from __future__ import annotations

import numpy as np

from crossover_twin.core.solver.passage import site_excitation_for
from crossover_twin.core.track.assembly import build_track
from crossover_twin.nodes.track_simulator import site_layout
from crossover_twin.nodes.vehicle_contact import site_inputs


def test_site_inputs_are_the_fused_passage_excitation_and_sections() -> None:
    layout, exc = site_inputs("default", (30.0, 60.0), sandc=True)
    ref = site_excitation_for(build_track(site_layout("default", 30.0, 60.0)))
    assert exc.x0 == ref.x0 and exc.dx == ref.dx
    np.testing.assert_array_equal(exc.eta, ref.eta)
    nose = layout.feature("nose")
    assert nose is not None and float(exc.eta[1].max()) > 0.5e-3  # the nose trajectory, 6ft rail
    six = [r for r in layout.rails if r.running and r.line == "down" and r.side == "6ft"]
    assert len(six) == 1 and any(f.x0 <= nose <= f.x1 for f in six[0].factors)


def test_site_inputs_without_sandc_or_features_are_zero() -> None:
    _, off = site_inputs("default", (30.0, 60.0), sandc=False)
    assert float(np.abs(off.eta).max()) == 0.0
    _, plain = site_inputs("plain", (-0.1, 18.9), sandc=True)  # no switch or nose on plain line
    assert float(np.abs(plain.eta).max()) == 0.0


def test_site_inputs_carry_the_track_states_weld_dips_as_the_fused_passage() -> None:
    """The weld dips of the degradation reach the vehicle side's excitation (through the
    TrackState) exactly as the fused passage's site_excitation_for of the degraded track."""
    from crossover_twin.core import degradation as dg
    from crossover_twin.nodes.vehicle_contact import weld_excitation

    welds = (dg.WeldDip("down", "cess", 40.0, 0.6e-3, 1.0), dg.WeldDip("up", "6ft", 45.0, 0.6e-3, 1.0))
    layout, exc = site_inputs("default", (30.0, 60.0), sandc=True, welds=welds)
    track = build_track(site_layout("default", 30.0, 60.0)).with_degradation(dg.DegradationState(welds=welds))
    ref = site_excitation_for(track)
    np.testing.assert_array_equal(exc.eta, ref.eta)
    _, no_weld = site_inputs("default", (30.0, 60.0), sandc=True)
    dip = exc.eta[0] - no_weld.eta[0]  # the Down cess dip at 40 m, 0.6 mm deep; Up welds ignored
    x = exc.x0 + exc.dx * np.arange(dip.size)
    assert abs(float(dip.max()) - 0.6e-3) < 1e-7  # the grid (5 mm) may miss the centre
    assert abs(float(x[int(np.argmax(dip))]) - 40.0) < 0.01
    np.testing.assert_array_equal(exc.eta[1], no_weld.eta[1])
    # without a site: the weld dips alone
    alone = weld_excitation(30.0, 60.0, welds)
    assert alone is not None and abs(float(alone.eta[0].max()) - 0.6e-3) < 1e-7
    assert float(np.abs(alone.eta[1]).max()) == 0.0
    assert weld_excitation(30.0, 60.0, welds[1:]) is None
