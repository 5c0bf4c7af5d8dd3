"""Simulator.state / restore_state and muslin.checkpoint: a run restored at a frame boundary
continues bit-identically to an uninterrupted one (moving collider, pins, self-collision)."""
import numpy as np
import pytest

import muslin
from tests.helpers.collider_meshes import icosphere
from muslin.checkpoint import CheckpointError, checkpoint_path, load_checkpoint, save_checkpoint
from muslin.scenes import grid_sheet


def make_sim(threads=1):
    SV, SF = icosphere(0.15, 2)
    V, F = grid_sheet(0.4, 0.4, 10, 10, origin=(-0.2, -0.2, 0.18), plane="xy")
    cloth = muslin.Cloth(V, F, "cotton", pinned=[0])
    return muslin.Simulator(cloth, threads=threads, partitions=2, self_collision=True,
                            colliders=[muslin.Collider(SV, SF, name="ball")]), SV


def drive(sim, SV, frames):
    for frame in frames:
        sim.set_collider_positions(0, SV + [0.0, 0.002 * frame, 0.001 * frame])
        sim.advance_frame(pin_targets=[[-0.2, -0.2 + 0.003 * frame, 0.18]])


def test_resume_from_checkpoint_is_bit_identical(tmp_path):
    reference, SV = make_sim()
    drive(reference, SV, range(1, 9))

    first, _ = make_sim()
    drive(first, SV, range(1, 5))
    path = checkpoint_path(tmp_path / "cloth.pc2")
    save_checkpoint(path, first.state(), frame=4, fingerprint={"vertices": [first._engine.total_vertices]})
    del first

    resumed, _ = make_sim(threads=2)
    state, frame = load_checkpoint(path, fingerprint={"vertices": [resumed._engine.total_vertices]})
    assert frame == 4
    resumed.restore_state(state)
    assert resumed.frame == 4 and resumed.step_count == 4 * resumed.substeps
    drive(resumed, SV, range(5, 9))
    assert reference.stats()["total_contacts"] > 0
    assert np.array_equal(np.asarray(resumed.positions()), np.asarray(reference.positions()))
    assert np.array_equal(np.asarray(resumed.velocities()), np.asarray(reference.velocities()))


def test_checkpoint_errors_are_clear(tmp_path):
    sim, _ = make_sim()
    with pytest.raises(CheckpointError, match="no checkpoint"):
        load_checkpoint(tmp_path / "missing.npz")
    path = tmp_path / "c.npz"
    save_checkpoint(path, sim.state(), frame=0, fingerprint={"vertices": [121]})
    with pytest.raises(CheckpointError, match="another scene"):
        load_checkpoint(path, fingerprint={"vertices": [99]})
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(CheckpointError, match="unreadable"):
        load_checkpoint(path)
    state = sim.state()
    state["positions"] = state["positions"][:-1]
    with pytest.raises(ValueError, match="positions and velocities must be"):
        sim.restore_state(state)
    with pytest.raises(ValueError, match="not a Simulator.state"):
        sim.restore_state({"positions": state["positions"]})


def test_totals_after_a_restore_count_only_the_steps_they_cover():
    """total_steps was the step counter, which a restored state sets to its own: 4 frames restored
    then 1 run read 15 steps against 3 steps' seconds (per-step times 5x too small)."""
    first, SV = make_sim()
    drive(first, SV, range(1, 5))
    assert first.stats()["total_steps"] == first.step_count == 4 * first.substeps
    resumed, _ = make_sim()
    resumed.restore_state(first.state())
    drive(resumed, SV, range(5, 6))
    s = resumed.stats()
    assert resumed.step_count == 5 * resumed.substeps
    assert s["total_steps"] == resumed.substeps and s["steps"] == 1
    assert s["total_cg_iterations"] >= s["total_steps"]  # the totals are these steps' own
