"""Names a physicist reads right: bending stiffness in N*m (the old `_nm` name warns), and the
vertex masses the engine integrates are readable."""
import numpy as np
import pytest

import muslin
from muslin.scenes import grid_sheet


def test_bending_stiffness_is_named_in_newton_metres_and_the_old_name_warns():
    m = muslin.Material(bending_stiffness_n_m=3e-5)
    assert m.bending_stiffness_n_m == 3e-5
    with pytest.warns(DeprecationWarning, match="bending_stiffness_n_m"):
        old = muslin.Material(bending_stiffness_nm=3e-5)
    assert old.bending_stiffness_n_m == 3e-5
    with pytest.warns(DeprecationWarning):
        assert m.bending_stiffness_nm == 3e-5
    with pytest.warns(DeprecationWarning):
        m.bending_stiffness_nm = 4e-5
    assert m.bending_stiffness_n_m == 4e-5
    assert "bending_stiffness_n_m" in repr(m)


def test_vertex_masses_are_the_lumped_rest_areas_times_density():
    V, T = grid_sheet(0.3, 0.2, 7, 5, plane="xy")
    rest = V.copy()
    start = V + np.r_[0.0, 0.0, 1.0]
    a = muslin.Cloth(start, T, muslin.Material(density_kg_m2=0.2), rest_vertices=rest)
    b = muslin.Cloth(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.0]]), np.array([[0, 1, 2], [1, 3, 2]], dtype=np.int32), muslin.Material(density_kg_m2=0.5))
    sim = muslin.Simulator([a, b])
    masses = sim.vertex_masses(0)
    area = 0.5 * np.linalg.norm(np.cross(rest[T[:, 1]] - rest[T[:, 0]], rest[T[:, 2]] - rest[T[:, 0]]), axis=1)
    expected = np.zeros(len(V))
    np.add.at(expected, T.ravel(), np.repeat(0.2 * area / 3, 3))
    np.testing.assert_allclose(masses, expected, rtol=1e-12)
    assert masses.sum() == pytest.approx(0.2 * 0.3 * 0.2)
    assert sim.vertex_masses(1).shape == (4,)
    with pytest.raises(IndexError, match="out of range"):
        sim.vertex_masses(2)
