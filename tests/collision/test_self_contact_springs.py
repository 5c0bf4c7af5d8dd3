"""Cloth-cloth contact springs in the implicit step (self_penalty.cpp): a layer lying on another comes
to rest at the contact distance, where with the repulsion impulses alone it never did (it fell
g h^2 unchecked in every step that began just outside the distance and was thrown back out)."""
import numpy as np
import pytest

import muslin
from muslin.scenes import grid_sheet
from muslin.simulation import default_setting

SELF_DISTANCE = default_setting("self_contact_distance_m")


def turned(vertices, degrees=30.0):
    """`vertices` turned about z, so no edge of a sheet runs parallel to one of the sheet below."""
    a = np.radians(degrees)
    return vertices @ np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]]).T


def layered_sheets(threads=1, height=SELF_DISTANCE - 1e-4, mirrored=False, **kwargs):
    """A 0.2 m cotton sheet (turned 30 degrees, so no edge runs parallel to one below) laid `height`
    (default 2.9 mm) above a pinned 0.4 m sheet; its rest shape lifted away, so the layers are not
    rest-close neighbours of each other.  `mirrored`: the top sheet's grid mirrored in x, so its
    diagonals run the other way over the bottom's."""
    bottom_v, bottom_f = grid_sheet(0.4, 0.4, 21, 21, origin=(-0.2, -0.2, 0.0), plane="xy")
    top_v, top_f = grid_sheet(0.2, 0.2, 11, 11, origin=(-0.1, -0.1, height), plane="xy")
    if mirrored:
        top_v, top_f = top_v * [-1.0, 1.0, 1.0], top_f[:, ::-1].copy()
    cloths = [muslin.Cloth(bottom_v, bottom_f, "cotton", name="bottom", pinned=np.arange(len(bottom_v))),
              muslin.Cloth(turned(top_v), top_f, "cotton", name="top", rest_vertices=top_v + [0, 0, 0.5])]
    return muslin.Simulator(cloths, threads=threads, **kwargs)


def settle(sim, seconds):
    """Runs `seconds`; returns the top sheet's largest vertex speed over the last frame's steps."""
    frames = int(round(seconds / (sim.dt * sim.substeps)))
    for _ in range(frames - 1):
        sim.advance_frame()
    speed = 0.0
    for _ in range(sim.substeps):
        sim.step()
        speed = max(speed, float(np.linalg.norm(sim.velocities(1), axis=1).max()))
    return speed


@pytest.mark.parametrize("height, mirrored", [(SELF_DISTANCE - 1e-4, False), (0.02, False), (0.02, True)])
def test_a_sheet_lying_on_a_sheet_comes_to_rest_at_the_contact_distance(height, mirrored):
    # laid just inside the distance, or dropped from 2 cm (it lands without bouncing off), also
    # with the top mesh cut the other way
    sim = layered_sheets(height=height, mirrored=mirrored)
    speed = settle(sim, 2.0)
    # 0.06 mm/s at 5 substeps (docs/benchmarks.md); 1.85 mm/s while the repulsion pushed out what
    # the springs held, 0.12 m/s with the impulses alone.  The bar: below 1 mm/s.
    assert speed < 1e-3, f"the top sheet still moves at {speed * 1e3:.2f} mm/s after 2 s"
    z = np.asarray(sim.positions(1))[:, 2]
    # at the distance, sunk at most g h^2 / self_contact_stiffness (68 um at h = 1/120 s; 2-23 um:
    # a vertex rests on several springs)
    assert z.min() > SELF_DISTANCE - 6.8e-5 and z.max() < SELF_DISTANCE + 1e-6, (z.min(), z.max())


def test_without_the_springs_the_layer_keeps_bouncing():
    # The defect the springs fix, kept visible: the impulses alone leave the layer moving.
    sim = layered_sheets(self_contact_stiffness=0.0)
    assert settle(sim, 1.0) > 0.03


def test_the_springs_are_bit_identical_for_one_and_two_threads():
    runs = []
    for threads in (1, 2):
        sim = layered_sheets(threads=threads, partitions=2)
        settle(sim, 0.25)
        runs.append(np.array(sim.positions(1)))
    assert np.array_equal(runs[0], runs[1])


@pytest.mark.parametrize("stiffness", [-1.0, float("nan"), 1e9])
def test_absurd_contact_stiffness_is_refused(stiffness):
    with pytest.raises(ValueError, match="self penalty_stiffness"):
        layered_sheets(self_contact_stiffness=stiffness)


def test_two_sheets_in_contact_fall_together_at_g():
    # The springs' Hessian is in the solve's operator, exactly: it resists only the motion of one
    # side against the other (sum_q w_q = 0), so a stack falls like a single sheet from the first
    # frame.  (As a diagonal alone it fell at a third of g; split about the previous step's motion,
    # at 7.0 and 9.2 m/s^2 in its first two frames.)
    lower_v, lower_f = grid_sheet(0.2, 0.2, 11, 11, origin=(-0.1, -0.1, 1.0), plane="xy")
    upper_v, upper_f = grid_sheet(0.2, 0.2, 11, 11, origin=(-0.1, -0.1, 1.0 + SELF_DISTANCE - 1e-4), plane="xy")
    cloths = [muslin.Cloth(lower_v, lower_f, "cotton", name="lower", rest_vertices=lower_v - [0, 0, 0.5]),
              muslin.Cloth(turned(upper_v), upper_f, "cotton", name="upper", rest_vertices=upper_v + [0, 0, 0.5])]
    sim = muslin.Simulator(cloths, threads=1, air_drag=0.0)
    fall = []
    for _ in range(8):
        sim.advance_frame()
        fall.append(-np.asarray(sim.velocities(0))[:, 2].mean())
    assert sim.stats()["total_self_contacts"] > 0
    acceleration = np.diff(fall) / (sim.dt * sim.substeps)
    assert np.all(np.abs(acceleration - 9.81) < 0.01 * 9.81), acceleration


def test_a_draped_sheet_with_cloth_friction_settles():
    # Cloth-cloth friction in the springs: a 0.8 m sheet with friction of its own draped on a sphere
    # folds onto itself.  The friction dampers stay on the diagonal: split about the previous step's
    # motion (session 12) their stiff sticking cap fed its lag back, 1.3 m/s at 1.5-2 s and growing
    # (the garment on the mannequin at 5 m/s after 4 s).  Settling, its folds still slip: the
    # largest speed over 2.5-3 s is 0.15 m/s (0.18 before the couplings' two-pass product, 0.19 on
    # session 12's main; over 1.5-2 s 0.24-0.30, chaotic: docs/benchmarks.md).  The sanitized build
    # (scripts/sanitize, other rounding) reads 0.49 here: the bound holds for this build's rounding,
    # not for every trajectory of the scene.  At the default 1/72 s step the folds slip faster: 0.31
    # m/s over 2.5-3 s and 0.23-0.36 in each half second up to 5 s (at 1/120 s: 0.21, and 0.17-0.29).
    from tests.helpers.collider_meshes import icosphere
    SV, SF = icosphere(0.2, 3)
    V, F = grid_sheet(0.8, 0.8, 41, 41, origin=(-0.4, -0.4, 0.23), plane="xy")
    sim = muslin.Simulator(muslin.Cloth(V, F, "cotton", friction=0.5), threads=2,
                           colliders=[muslin.Collider(SV, SF, contact_distance_m=0.005, friction=0.5)])
    for _ in range(60):
        sim.advance_frame()
    speed = 0.0
    for _ in range(12 * sim.substeps):
        sim.step()
        speed = max(speed, float(np.linalg.norm(sim.velocities(), axis=1).max()))
    assert sim.stats()["total_self_contacts"] > 0
    assert speed < 0.4, f"the draped sheet still moves at {speed:.2f} m/s at 2.5-3 s"
