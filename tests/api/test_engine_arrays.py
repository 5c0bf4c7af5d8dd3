"""Every array crossing the binding is checked: a wrong row count, a bad index or a non-finite
value raises ValueError/IndexError naming the problem, never reads out of bounds."""
import numpy as np
import pytest

import muslin
from muslin import _engine
from tests.helpers.simhelpers import small_sheet

V, T = small_sheet(4)


@pytest.fixture(scope="module")
def engine():
    return muslin.Simulator(muslin.Cloth(V, T, pinned=[0]))._engine


@pytest.mark.parametrize("method", ["elastic_energy", "elastic_forces", "stiffness"])
@pytest.mark.parametrize("rows", [0, 3, 15, 17, 32])
def test_elastic_diagnostics_check_rows(engine, method, rows):
    x = np.resize(V, (rows, 3))
    with pytest.raises(ValueError, match=rf"{method}: x has {rows} rows but the scene has 16 vertices"):
        getattr(engine, method)(x)


@pytest.mark.parametrize("method", ["elastic_energy", "elastic_forces", "stiffness"])
def test_elastic_diagnostics_reject_non_finite(engine, method):
    x = V.copy()
    x[3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN or infinite"):
        getattr(engine, method)(x)


def test_elastic_diagnostics_still_work(engine):
    assert engine.elastic_energy(V) == pytest.approx(0.0, abs=1e-12)
    assert engine.elastic_forces(V).shape == (16, 3)
    assert engine.stiffness(V).shape == (48, 48)


@pytest.mark.parametrize("call", ["positions", "velocities", "num_vertices", "num_pins", "pin_offset"])
@pytest.mark.parametrize("index", [-1, 1, 7])
def test_cloth_index_is_checked(engine, call, index):
    with pytest.raises(IndexError, match=rf"cloth index {index} out of range: the scene has 1 cloths"):
        getattr(engine, call)(index)


def test_mesh_primitives_reject_negative_index():
    with pytest.raises(ValueError, match="refers to vertex -1"):
        _engine.MeshPrimitives(np.array([[0, -1, 2]], dtype=np.int32))


def test_partitioned_matrix_checks_pairs_and_indices():
    with pytest.raises(ValueError, match=r"pair \(0, 5\) names a vertex outside \[0, 2\)"):
        _engine.PartitionedMatrix.from_dense(np.eye(6), [(0, 5)], 1)
    A = _engine.PartitionedMatrix.from_dense(np.eye(6), [(0, 1)], 1)
    with pytest.raises(IndexError, match="no part 7"):
        A.part_range(7)
    with pytest.raises(IndexError, match="no row 7"):
        A.blocks_of_row(7)
    with pytest.raises(ValueError, match="solve_direct: b and x_constrained need"):
        _engine.solve_direct(A, np.ones(3), np.ones(3), [True])


def test_bvh_refit_and_stream_check_counts():
    bvh = _engine.KDopBvh(V, T)
    with pytest.raises(ValueError, match="threads must be >= 1"):
        bvh.refit(V, threads=0)
    with pytest.raises(ValueError, match="at least 1"):
        _engine.stream_triad_gbps(-5)


@pytest.mark.parametrize("make", [
    lambda t: _engine.ClothDesc(V, t, _engine.Material(), []),
    lambda t: _engine.ColliderDesc(V, t),
    lambda t: _engine.KDopBvh(V, t),
    lambda t: _engine.MeshPrimitives(t),
])
def test_triangle_indices_beyond_int32_are_not_wrapped(make):
    # numpy's cast to int32 would turn 2**32 + 2 into 2, a valid-looking index.
    with pytest.raises(ValueError, match="beyond the 32-bit range"):
        make(np.vstack([T, [[0, 1, 2**32 + 2]]]).astype(np.int64))
    with pytest.raises(TypeError, match="integer array"):
        make(T.astype(np.float64) + 0.5)
    make(T.astype(np.uint16))
