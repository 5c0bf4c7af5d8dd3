"""Bad seams (issue 15 item 3) raise a clear ValueError/TypeError saying what is wrong and how to
fix it, before any simulation."""
import numpy as np
import pytest

import muslin
from tests.helpers.simhelpers import flat_grid

N = 3


def panels(flip_b=False):
    va, fa = flat_grid(N, N, 0.3)
    fb = fa[:, ::-1] if flip_b else fa
    V = np.concatenate([va, va + [0.35, 0.0, 0.0]])
    F = np.concatenate([fa, fb + len(va)])
    right = [j * (N + 1) + N for j in range(N + 1)]
    left = [len(va) + j * (N + 1) for j in range(N + 1)]
    return V, F, right, left


@pytest.mark.parametrize("seams, message", [
    ([([3, 7, 11, 15], [16, 20, 24, 99])], r"vertex 99, which is out of range \[0, 32\): sew existing vertices"),
    ([([3, 7, 11, 15], [16, 20, 24, -1])], r"vertex -1, which is out of range"),
    ([([3, 7, 11, 5], [16, 20, 24, 28])], r"vertex 5, which is not on a boundary edge .* sew boundary vertices"),
    ([([3, 7, 11], [16, 20, 24, 28])], r"3 vertices on side a but 4 on side b: sew sides of equal vertex count "
                                       r"\(resample"),
    ([([3, 7], [3, 20])], r"pair 0 joins vertex 3 to itself: sew two different vertices"),
    ([([3, 7], [16, 20]), ([16], [3])], r"seam 1 pair 0 sews vertices 16 and 3, already sewn by seam 0 pair 0: "
                                        r"list each pair once"),
    ([([3, 3], [16, 20])], r"side a lists vertex 3 twice"),
    ([([3, 7], [16, 20]), ([11], [20])], r"sew two corners of triangle .* sew each vertex to one partner"),
    ([([0], [1])], r"of one triangle: welding would collapse it"),
    ([([], [])], r"seam 0 is empty"),
    ([([3, 7, 11, 15], [28, 24, 20, 16])], r"normals disagree across the seam .* flip the winding of one panel"),
])
def test_bad_seams_name_what_is_wrong(seams, message):
    V, F, _, _ = panels()
    with pytest.raises(ValueError, match=message):
        muslin.Cloth(V, F, seams=seams)


def test_panels_wound_against_each_other_are_reported():
    V, F, right, left = panels(flip_b=True)
    with pytest.raises(ValueError, match=r"normals disagree across the seam"):
        muslin.Cloth(V, F, seams=[(right, left)])
    V, F, right, left = panels()
    assert len(muslin.Cloth(V, F, seams=[(right, left)]).seams) == 1  # the same seam, panels agreeing


@pytest.mark.parametrize("seams, error", [
    ([([0.5, 1.5], [16, 20])], TypeError),
    ([(np.array([[3, 7]]), [16, 20])], ValueError),
    ("3-16", TypeError),
    ([(3,)], TypeError),
])
def test_malformed_seams_are_type_or_value_errors(seams, error):
    V, F, _, _ = panels()
    with pytest.raises(error, match="seam"):
        muslin.Cloth(V, F, seams=seams)


def test_bad_seam_settings():
    V, F, right, left = panels()
    for stiffness in (0.0, -1.0, float("nan"), 1e12):
        with pytest.raises(ValueError, match=r"seam_stiffness_n_m must be in \(0, 1e9\]"):
            muslin.Cloth(V, F, seams=[(right, left)], seam_stiffness_n_m=stiffness)
    with pytest.raises(ValueError, match=r"weld_distance_m must be in \(0, 1\]"):
        muslin.Cloth(V, F, seams=[(right, left)], weld_distance_m=0.0)
    cloth = muslin.Cloth(V, F, seams=[(right, left)], weld_distance_m=0.002)
    with pytest.raises(ValueError, match=r"not above the cloth-cloth contact distance 0.003.*never weld"):
        muslin.Simulator(cloth)
    muslin.Simulator(cloth, self_collision=False)  # no contact to keep the sides apart: fine


def test_engine_rejects_bad_pairs_with_its_own_message():
    """The engine checks what it needs itself (for scripts that build ClothDesc directly)."""
    V, F, right, left = panels()
    for pairs, message in (([[3, 99]], "out of range"), ([[3, 3]], "to itself"), ([[3, 16], [16, 3]], "twice")):
        desc = muslin._engine.ClothDesc(V, F, muslin.Material(), [], seam_pairs=pairs)
        with pytest.raises(ValueError, match=message):
            muslin._engine.Simulator([desc], muslin._engine.SimulatorParams(), [])
