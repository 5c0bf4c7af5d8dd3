"""A checkpoint or state resumes only the scene it was taken from: same vertex count is not enough,
the rest geometry, topology, materials, pins and solver settings must match too."""
import numpy as np
import pytest

import muslin
from muslin import scene_bake as sb
from muslin.checkpoint import CheckpointError, checkpoint_path, load_checkpoint, save_checkpoint
from tests.api.test_scene_bake import SETTINGS, box_collider, corner_weights, sheet
from tests.helpers.simhelpers import small_sheet

V, T = small_sheet(5)


def _sim(vertices=V, triangles=T, material="cotton", pinned=(0,), **kwargs):
    return muslin.Simulator(muslin.Cloth(vertices, triangles, material, pinned=list(pinned)), **kwargs)


def _stepped(**kwargs):
    sim = _sim(**kwargs)
    sim.advance_frame()
    return sim


@pytest.mark.parametrize("other", [
    dict(vertices=2.0 * V),                                   # edited mesh, same vertex count
    dict(triangles=T[:, ::-1].copy()),                        # same vertices, other topology (winding)
    dict(material="denim"),
])
def test_restore_state_refuses_another_scene(other):
    state = _stepped().state()
    with pytest.raises(ValueError, match="restore_state: the state was taken from another scene"):
        _sim(**other).restore_state(state)


def test_restore_state_accepts_same_scene_with_other_pins_or_threads():
    first = _stepped()
    for target in (_sim(pinned=(0, 4)), _sim(threads=2)):
        target.restore_state(first.state())
        np.testing.assert_array_equal(target.positions(), first.positions())


def test_state_without_scene_hash_is_refused():
    state = dict(_stepped().state())
    del state["scene_hash"]
    with pytest.raises(ValueError, match="not a Simulator.state"):
        _sim().restore_state(state)


def test_checkpoint_round_trip_keeps_scene_hash(tmp_path):
    sim = _stepped()
    path = checkpoint_path(tmp_path / "c.pc2")
    save_checkpoint(path, sim.state(), frame=1)
    state, frame = load_checkpoint(path)
    assert state["scene_hash"] == sim.state()["scene_hash"]
    _sim().restore_state(state)
    with pytest.raises(ValueError, match="another scene"):
        _sim(vertices=V * 1.5).restore_state(state)


def _bake(tmp_path, scale=1.0, material="cotton", quality="DRAFT", pin_threshold=0.5, rest_scale=None):
    mesh = sheet("a")
    mesh = type(mesh)(name=mesh.name, vertices=mesh.vertices * scale, triangles=mesh.triangles)
    rest = None if rest_scale is None else mesh.vertices * rest_scale
    cloths = [sb.ClothSpec(mesh, str(tmp_path / "a.pc2"), material, pin_weights=corner_weights(mesh),
                           pin_threshold=pin_threshold, rest_vertices=rest)]
    floor = box_collider()

    def motion(frame):
        return sb.SceneFrame(cloths=[sb.ClothFrame(pin_source=mesh.vertices)], colliders=[floor.vertices])

    settings = sb.BakeSettings(substeps=SETTINGS.substeps, threads=1, quality=quality)
    return sb.SceneBake(cloths, [floor], 1, 6, motion, settings)


@pytest.mark.parametrize("edit", [dict(scale=2.0), dict(material="denim"), dict(quality="STANDARD"),
                                  dict(pin_threshold=0.9), dict(rest_scale=1.01)])
def test_resume_after_editing_the_scene_is_refused(tmp_path, edit):
    _bake(tmp_path).run(on_frame=lambda p: p.frame < 3)
    with pytest.raises(CheckpointError, match="another scene .*scene_sha256"):
        _bake(tmp_path, **edit).run(resume=True)
    assert _bake(tmp_path).run(resume=True).resumed_from == 3
