"""Absurd but well-formed parameters: refused up front with a message that says why, or stopped by
the step (SimulationError) before they turn into garbage."""
import numpy as np
import pytest

import muslin
from tests.helpers.simhelpers import small_sheet


@pytest.mark.parametrize("modulus", [1e11, 1e12, 1e300])
def test_youngs_modulus_beyond_any_fabric_is_refused(modulus):
    with pytest.raises(ValueError, match=r"youngs_modulus_pa = .* Pa is outside \(0, 1e\+10\]: fabrics are about"):
        muslin.Material(youngs_modulus_pa=modulus)


def test_presets_are_plausible():
    for name in muslin.material_presets():
        muslin.Material.preset(name).validate()


def _millimetre_sheet():
    # A 1 mm sheet of 0.1 mm edges: a mesh modelled in millimetres and read as metres.
    return small_sheet(11, size=1e-3)


def test_edges_far_below_the_contact_distance_are_refused_with_self_collision():
    V, T = _millimetre_sheet()
    with pytest.raises(ValueError, match=r"median edge is 0.1 mm, less than 1/10 of self_contact_distance_m = 3 mm"):
        muslin.Simulator(muslin.Cloth(V, T, pinned=[0]))
    # the fixes the message names work
    muslin.Simulator(muslin.Cloth(V, T, pinned=[0]), self_contact_distance_m=1e-4)
    muslin.Simulator(muslin.Cloth(V, T, pinned=[0]), self_collision=False)


def test_millimetre_sheet_without_self_collision_stops_instead_of_running_away():
    V, T = _millimetre_sheet()
    sim = muslin.Simulator(muslin.Cloth(V, T, pinned=[0]), self_collision=False)
    try:
        for _ in range(24):
            sim.advance_frame()
    except muslin.SimulationError as error:
        assert "unstable" in str(error) or "did not converge" in str(error)
    positions = np.array(sim.positions())
    assert np.isfinite(positions).all() and np.abs(positions).max() < 100.0


def test_stiff_but_plausible_material_runs_or_stops_cleanly():
    V, T = small_sheet(6)
    sim = muslin.Simulator(muslin.Cloth(V, T, muslin.Material(youngs_modulus_pa=1e10), pinned=[0, 5]))
    try:
        for _ in range(5):
            sim.advance_frame()
    except muslin.SimulationError:
        pass
    assert np.isfinite(np.array(sim.positions())).all()
    assert sim.kinetic_energy() < 10.0
