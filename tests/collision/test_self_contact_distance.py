"""Cloth-cloth contact distance per cloth (issue 14 item 5): Cloth(self_contact_distance_m=...) at
most the simulator's; a pair of cloths keeps the mean of the two cloths' distances."""
import numpy as np
import pytest

import muslin
from muslin.scenes import grid_sheet

SIM_DISTANCE = 0.003  # the simulator's default self_contact_distance_m


def resting_gap(top_distance=None, bottom_distance=None, frames=12):
    """A 6 cm sheet dropped from 6 mm onto a pinned 20 cm sheet; returns the mean height of the top
    sheet's vertices above the bottom one after `frames` frames."""
    BV, BF = grid_sheet(0.2, 0.2, 11, 11, origin=(-0.1, -0.1, 0.0), plane="xy")
    TV, TF = grid_sheet(0.06, 0.06, 4, 4, origin=(-0.03, -0.03, 0.006), plane="xy")
    a = np.radians(30.0)  # no top edge parallel to a bottom one (arbitrary edge-edge normals)
    spin = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    cloths = [muslin.Cloth(BV, BF, name="bottom", pinned=np.arange(len(BV)), self_contact_distance_m=bottom_distance),
              muslin.Cloth(TV @ spin.T, TF, name="top", self_contact_distance_m=top_distance)]
    sim = muslin.Simulator(cloths, air_drag=0.0)
    for _ in range(frames):
        sim.advance_frame()
    return sim.positions(1)[:, 2].mean()


def test_a_cloth_with_a_smaller_distance_rests_closer_at_the_mean_of_the_pair():
    # The repulsion lets a resting layer hover about its contact distance (a little inside it after
    # the fall, a little beyond it after a push), so each gap is checked to +-25%.
    default = resting_gap()
    assert default == pytest.approx(SIM_DISTANCE, rel=0.25)
    # pair distance (0.001 + 0.003) / 2 = 0.002
    thin = resting_gap(top_distance=0.001)
    assert thin == pytest.approx(0.002, rel=0.25) and thin < 0.8 * default
    # both at 0.001
    thinner = resting_gap(top_distance=0.001, bottom_distance=0.001)
    assert thinner == pytest.approx(0.001, rel=0.25)
    # a cloth given the simulator's distance is the default, bit for bit
    assert resting_gap(top_distance=SIM_DISTANCE, bottom_distance=SIM_DISTANCE) == default


def test_a_cloth_distance_above_the_simulators_or_out_of_range_raises():
    V, F = grid_sheet(0.1, 0.1, 4, 4)
    with pytest.raises(ValueError, match="exceeds the simulator's"):
        muslin.Simulator(muslin.Cloth(V, F, name="wide", self_contact_distance_m=0.01))
    for bad in (0.0, -1.0, float("nan"), 2.0):
        with pytest.raises(ValueError, match="self_contact_distance_m must be in"):
            muslin.Cloth(V, F, self_contact_distance_m=bad)
    with pytest.raises(TypeError):
        muslin.Cloth(V, F, self_contact_distance_m="thin")
