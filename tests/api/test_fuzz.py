"""Property-based fuzzing of the public API (Hypothesis): random shapes, dtypes, NaN/inf, index
ranges, degenerate and duplicate triangles, parameters across the whole float range, corrupted
caches and checkpoints.  Every case either runs to a finite, plausible state or raises
ValueError / TypeError / SimulationError with a message: never a crash, a hang or silent garbage.

CI runs a fixed, derandomized set of 100 examples per property (about 5 s); for a longer hunt with
fresh random examples run ``MUSLIN_FUZZ_EXAMPLES=2000 python -m pytest tests/api/test_fuzz.py``.
"""
from __future__ import annotations

import os

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra import numpy as hnp  # noqa: E402

import muslin  # noqa: E402
from muslin.cache import PC2Writer, read_pc2  # noqa: E402
from muslin.checkpoint import CheckpointError, load_checkpoint, save_checkpoint  # noqa: E402
from tests.helpers.simhelpers import small_sheet  # noqa: E402

EXAMPLES = int(os.environ.get("MUSLIN_FUZZ_EXAMPLES", "100"))
# CI: a fixed set of examples; a longer run by hand draws new ones (Hypothesis prints any failure).
FUZZ = settings(derandomize="MUSLIN_FUZZ_EXAMPLES" not in os.environ, max_examples=EXAMPLES, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.function_scoped_fixture])
ALLOWED = (ValueError, TypeError, muslin.SimulationError)
V, T = small_sheet(4)

any_float = st.floats(allow_nan=True, allow_infinity=True, width=64)


def _check_message(error: Exception) -> None:
    assert isinstance(error, ALLOWED), f"{type(error).__name__}: {error}"
    assert len(str(error)) > 10, f"{type(error).__name__} without a useful message: {error!r}"


def _plausible(sim: muslin.Simulator) -> None:
    for i in range(sim.num_cloths):
        x = np.array(sim.positions(i))
        assert np.isfinite(x).all()
        assert np.isfinite(np.array(sim.velocities(i))).all()
    assert np.isfinite(sim.kinetic_energy())


def _try_sim(make, steps=1) -> None:
    try:
        sim = make()
        for _ in range(steps):
            sim.step()
    except ALLOWED as error:
        _check_message(error)
        return
    _plausible(sim)


@st.composite
def meshes(draw):
    n = draw(st.integers(3, 12))
    dtype = draw(st.sampled_from([np.float64, np.float32, np.int64, np.int32, np.float16]))
    vertices = draw(hnp.arrays(dtype, (n, draw(st.sampled_from([3, 3, 3, 2, 4]))),
                               elements=st.floats(-2, 2, width=16) if dtype == np.float16 else
                               (st.integers(-2, 2) if np.issubdtype(dtype, np.integer) else
                                st.one_of(st.floats(-2, 2, width=32), st.just(np.nan), st.just(np.inf)))))
    m = draw(st.integers(0, 10))
    triangles = draw(hnp.arrays(np.int64, (m, draw(st.sampled_from([3, 3, 3, 2]))), elements=st.integers(-2, n + 1)))
    if draw(st.booleans()) and m:
        triangles = np.vstack([triangles, triangles[:1]])  # a duplicate
    pinned = draw(st.lists(st.integers(-1, n), max_size=3))
    return vertices, triangles, pinned


@FUZZ
@given(meshes())
def test_fuzz_cloth_geometry(mesh):
    vertices, triangles, pinned = mesh
    _try_sim(lambda: muslin.Simulator(muslin.Cloth(vertices, triangles, pinned=pinned), self_collision=True))


SETTINGS_FLOATS = ["dt", "air_drag", "cg_tolerance", "ssor_omega", "max_speed_m_s", "contact_stiffness",
                   "self_contact_distance_m"]
SETTINGS_INTS = ["substeps", "threads", "cg_max_iterations", "partitions", "impulse_iterations",
                 "self_impulse_iterations", "self_zone_iterations"]


@FUZZ
@given(st.dictionaries(st.sampled_from(SETTINGS_FLOATS), any_float, max_size=3),
       st.dictionaries(st.sampled_from(SETTINGS_INTS), st.integers(-5, 10**10), max_size=2),
       st.lists(any_float, min_size=3, max_size=3))
def test_fuzz_simulator_settings(floats, ints, gravity):
    if "substeps" in ints:
        ints["substeps"] = min(ints["substeps"], 10**12)
    _try_sim(lambda: muslin.Simulator(muslin.Cloth(V, T, pinned=[0]), gravity=gravity, **floats, **ints), steps=2)


MATERIAL_FIELDS = ["density_kg_m2", "thickness_m", "youngs_modulus_pa", "poisson_ratio", "bending_stiffness_n_m",
                   "damping_s"]


@FUZZ
@given(st.dictionaries(st.sampled_from(MATERIAL_FIELDS), any_float, min_size=1, max_size=3))
def test_fuzz_material(fields):
    _try_sim(lambda: muslin.Simulator(muslin.Cloth(V, T, muslin.Material(**fields), pinned=[0])), steps=3)


@FUZZ
@given(hnp.arrays(np.float64, st.tuples(st.integers(0, 20), st.integers(1, 4)),
                  elements=st.one_of(st.floats(-1, 1), st.just(np.nan))),
       st.sampled_from(["elastic_energy", "elastic_forces", "stiffness"]))
def test_fuzz_engine_diagnostics(x, method):
    engine = muslin.Simulator(muslin.Cloth(V, T))._engine
    try:
        value = np.asarray(getattr(engine, method)(x))
    except ALLOWED as error:
        _check_message(error)
        return
    assert x.shape == V.shape and np.isfinite(value).all()


@FUZZ
@given(st.lists(st.tuples(st.integers(0, 200), st.integers(0, 255)), min_size=1, max_size=6),
       st.integers(0, 200))
def test_fuzz_corrupted_pc2(tmp_path_factory, flips, cut):
    path = tmp_path_factory.mktemp("pc2") / "c.pc2"
    with PC2Writer(path, num_points=4) as writer:
        for k in range(3):
            writer.write_frame(np.full((4, 3), float(k)))
    data = bytearray(path.read_bytes())
    for offset, value in flips:
        if offset < len(data):
            data[offset] = value
    path.write_bytes(bytes(data[: max(cut, 0)] if cut < len(data) else data))
    try:
        frames, header = read_pc2(path)
    except ValueError as error:
        _check_message(error)
        return
    assert frames.shape == (header["num_samples_readable"], header["num_points"], 3)
    assert np.isfinite(header["sample_rate"]) and header["sample_rate"] > 0


@FUZZ
@given(st.lists(st.tuples(st.integers(0, 4000), st.integers(0, 255)), min_size=1, max_size=8),
       st.integers(0, 5000))
def test_fuzz_corrupted_checkpoint(tmp_path_factory, flips, cut):
    sim = muslin.Simulator(muslin.Cloth(V, T, pinned=[0]))
    sim.step()
    path = tmp_path_factory.mktemp("ckpt") / "c.state.npz"
    save_checkpoint(path, sim.state(), frame=1)
    data = bytearray(path.read_bytes())
    for offset, value in flips:
        if offset < len(data):
            data[offset] = value
    path.write_bytes(bytes(data[:cut]) if cut < len(data) else bytes(data))
    try:
        state, _ = load_checkpoint(path)
        fresh = muslin.Simulator(muslin.Cloth(V, T, pinned=[0]))
        fresh.restore_state(state)
        fresh.step()
    except CheckpointError as error:
        _check_message(error)
        return
    except ALLOWED as error:
        _check_message(error)
        return
    _plausible(fresh)
