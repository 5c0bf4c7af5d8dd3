"""Two cloths modelled as stacked layers (a lining, sheets on a bed), closer in the rest shape than
the cloth-cloth contact distance, are layers kept apart by the repulsion, not rest-close neighbours:
that rule (unwelded seams, fine meshes) holds within one cloth only (self_rest_close.cpp)."""
import numpy as np

import muslin
from muslin.intersections import count_intersections
from muslin.scenes import grid_sheet

SELF_DISTANCE = 0.003  # the simulator's default self_contact_distance_m


def test_a_sheet_modelled_2_mm_above_another_is_held_at_the_contact_distance():
    BV, BF = grid_sheet(0.2, 0.2, 11, 11, origin=(-0.1, -0.1, 0.0), plane="xy")
    TV, TF = grid_sheet(0.06, 0.06, 4, 4, origin=(-0.03, -0.03, 0.002), plane="xy")
    a = np.radians(30.0)  # no top edge parallel to one below (parallel edges have arbitrary normals)
    TV = TV @ np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]]).T
    cloths = [muslin.Cloth(BV, BF, "cotton", name="bottom", pinned=np.arange(len(BV))),
              muslin.Cloth(TV, TF, "cotton", name="top")]
    sim = muslin.Simulator(cloths, threads=1)
    for frame in range(8):
        sim.advance_frame()
        X = np.concatenate([sim.positions(0), sim.positions(1)])
        F = np.concatenate([BF, TF + len(BV)])
        assert count_intersections(X, F)["self"] == 0, f"frame {frame}"
    gap = sim.positions(1)[:, 2].min()
    # Pushed out to the contact layer and resting on it, not sunk to the 0.3 mm CCD layer.
    assert gap > 0.8 * SELF_DISTANCE, gap
    assert sim.stats()["total_impact_zones"] == 0
