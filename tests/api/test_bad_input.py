"""Bad input raises a Python exception that names the problem and the fix; never a crash."""
import numpy as np
import pytest

import muslin
from tests.helpers.simhelpers import small_sheet

V, T = small_sheet(4)


def cloth(**overrides):
    args = dict(vertices=V, triangles=T, material="cotton", pinned=None)
    args.update(overrides)
    return muslin.Cloth(**args)


@pytest.mark.parametrize("vertices, error, message", [
    (V[:, :2], ValueError, r"shape \(n, 3\)"),
    (V.ravel(), ValueError, r"shape \(n, 3\)"),
    (V.astype(str), TypeError, "numeric"),
    (V.astype(complex), TypeError, "numeric"),
    (np.where(np.arange(len(V))[:, None] == 2, np.nan, V), ValueError, "row 2 has a NaN"),
    (np.where(np.arange(len(V))[:, None] == 1, np.inf, V), ValueError, "row 1 has a NaN or infinite"),
])
def test_bad_vertices(vertices, error, message):
    with pytest.raises(error, match=message):
        cloth(vertices=vertices)


@pytest.mark.parametrize("triangles, error, message", [
    (T[:, :2], ValueError, r"shape \(m, 3\)"),
    (T.astype(np.float64), TypeError, "integer"),
    (np.vstack([T, [[0, 1, 99]]]), ValueError, "out of range"),
    (np.vstack([T, [[0, -1, 2]]]), ValueError, "out of range"),
    (np.vstack([T, [[0, 0, 2]]]), ValueError, "repeats a vertex"),
    (np.vstack([T, T[3][[2, 0, 1]]]), ValueError, "duplicates"),
])
def test_bad_triangles(triangles, error, message):
    with pytest.raises(error, match=message):
        muslin.Simulator(cloth(triangles=triangles))


def test_zero_area_triangle_is_named():
    collinear = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0]], float)
    with pytest.raises(ValueError, match=r"triangle 0 .*zero area"):
        muslin.Simulator(muslin.Cloth(collinear, [[0, 1, 2], [0, 1, 3]]))


def test_empty_mesh():
    with pytest.raises(ValueError, match="empty"):
        muslin.Cloth(np.zeros((0, 3)), np.zeros((0, 3), int))
    with pytest.raises(ValueError, match="empty"):
        muslin.Cloth(V, np.zeros((0, 3), int))


def test_unreferenced_vertex():
    with pytest.raises(ValueError, match="vertex 16 belongs to no triangle"):
        muslin.Simulator(cloth(vertices=np.vstack([V, [[5, 5, 5]]])))


@pytest.mark.parametrize("pinned, error, message", [
    ([0, 16], ValueError, "pinned index 16 is out of range"),
    ([-1], ValueError, "pinned index -1 is out of range"),
    ([2, 2], ValueError, "listed twice"),
    ([0.5], TypeError, "integer"),
    ([[0, 1]], ValueError, "1-D"),
])
def test_bad_pins(pinned, error, message):
    with pytest.raises(error, match=message):
        muslin.Simulator(cloth(pinned=pinned))


@pytest.mark.parametrize("field, value, message", [
    ("density_kg_m2", 0.0, "density_kg_m2"),
    ("density_kg_m2", -1.0, "density_kg_m2"),
    ("thickness_m", 0.0, "thickness_m"),
    ("youngs_modulus_pa", -5.0, "youngs_modulus_pa"),
    ("poisson_ratio", 0.5, r"\[0, 0.5\)"),
    ("poisson_ratio", -0.1, r"\[0, 0.5\)"),
    ("bending_stiffness_n_m", float("nan"), "bending_stiffness_n_m"),
])
def test_bad_material(field, value, message):
    with pytest.raises(ValueError, match=message):
        muslin.Material(**{field: value})


def test_unknown_preset_lists_the_choices():
    with pytest.raises(ValueError, match="choose one of .*cotton"):
        cloth(material="velvet")
    with pytest.raises(TypeError, match="preset name"):
        cloth(material=3)


@pytest.mark.parametrize("kwargs, message", [
    (dict(dt=0.0), "dt must be a positive"),
    (dict(dt=-1e-3), "dt must be a positive"),
    (dict(dt=5.0), "too large"),
    (dict(substeps=0), "substeps"),
    (dict(threads=0), "threads"),
    (dict(air_drag=-1.0), "air_drag"),
    (dict(cg_tolerance=0.0), "cg_tolerance"),
    (dict(gravity=(0, 0)), "gravity"),
])
def test_bad_simulator_parameters(kwargs, message):
    with pytest.raises(ValueError, match=message):
        muslin.Simulator(cloth(), **kwargs)


def test_bad_pin_targets():
    sim = muslin.Simulator(cloth(pinned=[0, 3]))
    with pytest.raises(ValueError, match="has 1 rows but cloth 'cloth' has 2 pinned"):
        sim.step(pin_targets=np.zeros((1, 3)))
    with pytest.raises(ValueError, match="NaN"):
        sim.advance_frame(pin_targets=np.full((2, 3), np.nan))
    with pytest.raises(IndexError, match="cloth index 1 out of range"):
        sim.positions(1)
    assert sim.step_count == 0


def test_a_bad_collider_is_named_by_its_index_in_the_scene():
    V = np.array([[-1.0, -1.0, -0.1], [1.0, -1.0, -0.1], [1.0, 1.0, -0.1], [-1.0, 1.0, -0.1]])
    F = np.array([[0, 1, 2], [0, 2, 3]], np.int32)
    good = muslin.Collider(V, F, name="floor")
    bad = muslin.Collider(V, F, friction=-1.0, name="wall")
    with pytest.raises(ValueError, match=r"collider 2 \('wall'\): friction must be"):
        muslin.Simulator(cloth(), colliders=[good, good, bad])


def test_the_python_defaults_are_the_engines():
    import inspect
    engine = muslin._engine.SimulatorParams()
    defaults = {k: p.default for k, p in inspect.signature(muslin.Simulator).parameters.items()}
    # dt, substeps and cg_tolerance come from the quality level, whose "default" is the engine's.
    assert defaults["quality"] == "default" and defaults["dt"] is None and defaults["cg_tolerance"] is None
    default = muslin.quality.QUALITY_LEVELS["default"]
    assert (default.step_s, default.substeps_per_frame, default.cg_tolerance) == (
        pytest.approx(engine.dt), engine.substeps, engine.cg.tolerance)
    assert default.impulse_iterations == engine.collision.impulse_iterations == engine.self_collision.impulse_iterations
    assert defaults["contact_stiffness"] == engine.collision.penalty_stiffness
    assert defaults["self_contact_distance_m"] == engine.self_collision.contact_distance_m
    assert defaults["collision_strategy"] == engine.collision.traversal.strategy
    collider = inspect.signature(muslin.Collider).parameters["contact_distance_m"].default
    assert collider == muslin._engine.ColliderDesc().contact_distance_m
