"""Collision control per cloth and per collider (issue 14, item 5): a cloth's collision collection
(the colliders it sees; the others it passes through) and one-sided colliders (only the front of
each face, by its winding, repels cloth)."""
import numpy as np
import pytest

import muslin
from muslin.scenes import grid_sheet

FAST = dict(self_collision=False, quality="draft")


def floor(z=0.0, name="floor", one_sided=False, flip=False):
    """A 1 m square at height z, its front facing +z (-z if flipped)."""
    v, t = grid_sheet(1.0, 1.0, 2, 2, origin=(-0.5, -0.5, z), plane="xy")
    if flip:
        t = t[:, ::-1]
    return muslin.Collider(v, t, contact_distance_m=0.005, friction=0.3, name=name, one_sided=one_sided)


def sheet(z, name="sheet", **kwargs):
    v, t = grid_sheet(0.2, 0.2, 5, 5, origin=(-0.1, -0.1, z), plane="xy")
    return muslin.Cloth(v, t, "cotton", name=name, **kwargs)


def run(sim, frames):
    for _ in range(frames):
        sim.advance_frame()


def test_a_collider_outside_a_cloths_collection_is_passed_through():
    """Two sheets fall onto two floors: 'a' sees only the high floor, 'b' only the low one."""
    high, low = floor(0.0, "high"), floor(-0.3, "low")
    a = sheet(0.05, "a", collide_with=["high"])
    b = sheet(0.10, "b", collide_with=[low])
    sim = muslin.Simulator([a, b], colliders=[high, low], **FAST)
    run(sim, 24)
    za, zb = sim.positions(0)[:, 2], sim.positions(1)[:, 2]
    assert za.min() > 0.0 and za.max() < 0.02          # resting on the high floor
    assert zb.min() > -0.3 and zb.max() < -0.28        # through the high floor, onto the low one
    # a cloth with an empty collection falls through both; None sees both
    none = muslin.Simulator(sheet(0.05, collide_with=()), colliders=[floor(0.0)], **FAST)
    run(none, 12)
    assert none.positions()[:, 2].max() < -0.1
    both = muslin.Simulator(sheet(0.05), colliders=[floor(0.0)], **FAST)
    run(both, 24)
    assert both.positions()[:, 2].min() > 0.0


def test_collections_are_bit_identical_for_any_thread_count():
    def once(threads):
        sim = muslin.Simulator([sheet(0.05, "a", collide_with=["high"]), sheet(0.1, "b", collide_with=[])],
                               colliders=[floor(0.0, "high"), floor(-0.3, "low")], threads=threads, partitions=2,
                               quality="draft")
        run(sim, 10)
        return np.vstack([sim.positions(0), sim.positions(1)])

    assert np.array_equal(once(1), once(2))


@pytest.mark.parametrize("one_sided, passes", [(True, True), (False, False)])
def test_cloth_rising_from_behind_passes_a_one_sided_floor_but_not_a_two_sided_one(one_sided, passes):
    """Gravity up: a sheet 5 cm below a floor whose front faces up rises through it when the floor is
    one-sided (it comes from behind); a two-sided floor holds it below."""
    sim = muslin.Simulator(sheet(-0.05), colliders=[floor(0.0, one_sided=one_sided)], gravity=(0.0, 0.0, 9.81), **FAST)
    run(sim, 12)
    z = sim.positions()[:, 2]
    if passes:
        assert z.min() > 0.05
    else:
        assert z.max() < 0.0


def test_a_one_sided_floor_still_holds_cloth_falling_on_its_front():
    sim = muslin.Simulator(sheet(0.05), colliders=[floor(0.0, one_sided=True)], **FAST)
    run(sim, 24)
    z = sim.positions()[:, 2]
    assert z.min() > 0.0 and z.max() < 0.02


@pytest.mark.parametrize("flip", [False, True])
def test_cloth_just_behind_a_one_sided_face_is_pushed_out_to_its_front(flip):
    """No gravity, the sheet 2 mm behind the face (within the 5 mm contact distance): one-sided, it
    ends on the front side; the front is the winding's normal, so flipping the triangles flips it."""
    z0 = -0.002 if not flip else 0.002
    sim = muslin.Simulator(sheet(z0), colliders=[floor(0.0, one_sided=True, flip=flip)], gravity=(0, 0, 0), **FAST)
    run(sim, 12)
    z = sim.positions()[:, 2]
    if not flip:
        assert z.min() > 0.0
    else:
        assert z.max() < 0.0
    two_sided = muslin.Simulator(sheet(z0), colliders=[floor(0.0, flip=flip)], gravity=(0, 0, 0), **FAST)
    run(two_sided, 12)
    assert np.sign(two_sided.positions()[:, 2]).tolist() == [np.sign(z0)] * len(z)   # pushed away, same side


def test_bad_collision_collections_raise_value_error_naming_the_cloth():
    with pytest.raises(ValueError, match=r"cloth 'a'.*collider 'nope'.*not"):
        muslin.Simulator(sheet(0.05, "a", collide_with=["nope"]), colliders=[floor()], **FAST)
    stranger = floor(name="stranger")
    with pytest.raises(ValueError, match=r"cloth 'a'.*'stranger'.*not one of the simulator's colliders"):
        muslin.Simulator(sheet(0.05, "a", collide_with=[stranger]), colliders=[floor()], **FAST)
    with pytest.raises(ValueError, match=r"cloth 'a'.*twice"):
        muslin.Simulator(sheet(0.05, "a", collide_with=["floor", "floor"]), colliders=[floor()], **FAST)
    with pytest.raises(TypeError, match=r"cloth 'a'.*collide_with"):
        sheet(0.05, "a", collide_with=[3])
    v, t = grid_sheet(0.2, 0.2, 3, 3, plane="xy")
    with pytest.raises(ValueError, match=r"cloth 0 \('a'\).*collider 2.*1 colliders"):
        muslin._engine.Simulator([muslin._engine.ClothDesc(v, t, muslin.Material(), [], "a", colliders=[2])],
                                 muslin._engine.SimulatorParams(), [floor()._desc()])


@pytest.mark.parametrize("upper_self_collision", [True, False])
def test_a_cloth_with_self_collision_off_passes_through_the_other_cloth(upper_self_collision):
    """Two sheets dropped on a floor, the upper 1 cm over the lower: with cloth-cloth contact the
    upper lands on the lower (no crossing); with the upper's switch off it falls through to the floor."""
    from muslin.intersections import first_crossing

    lower = sheet(0.01, "lower")
    v, t = grid_sheet(0.1, 0.1, 4, 4, origin=(-0.05, -0.05, 0.02), plane="xy")
    upper = muslin.Cloth(v, t, "cotton", name="upper", self_collision=upper_self_collision)
    sim = muslin.Simulator([lower, upper], colliders=[floor(0.0)], quality="draft", self_collision=True)
    run(sim, 24)
    lo, up = np.array(sim.positions(0)), np.array(sim.positions(1))
    if upper_self_collision:
        # Resting on the lower sheet: no crossing, and above it where it lies (not above the lower
        # sheet's highest wrinkle anywhere, which depends on the last bits of the dynamics: it failed
        # under the sanitizer build's rounding with no crossing).
        assert first_crossing(lo, lower.triangles, up, upper.triangles) is None
        below = np.linalg.norm(lo[:, None, :2] - up[None, :, :2], axis=2).argmin(axis=0)
        assert (up[:, 2] > lo[below, 2]).all()
    else:
        assert up[:, 2].max() < lo[:, 2].min() + 0.001     # at the floor's contact distance, with the lower one
