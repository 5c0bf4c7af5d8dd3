"""Fork rule (docs/reliability.md): a child forked after a threaded step finishes, serially, with
the same numbers, instead of hanging in libgomp."""
import multiprocessing

import numpy as np
import pytest

import muslin
from muslin import _engine
from tests.helpers.simhelpers import small_sheet


def _sim(n=24, threads=2, **kwargs):
    V, T = small_sheet(n, size=0.5)
    return muslin.Simulator(muslin.Cloth(V, T, pinned=[0, n - 1]), threads=threads, **kwargs)


def _child_frame(queue):
    sim = _sim(threads=2)
    sim.advance_frame()
    queue.put((_engine.serial_after_fork(), np.array(sim.positions())))


def test_forked_child_after_threaded_step_finishes_serially():
    parent = _sim(threads=2)
    parent.advance_frame()  # the parent's libgomp now has a thread pool
    context = multiprocessing.get_context("fork")
    queue = context.Queue()
    child = context.Process(target=_child_frame, args=(queue,))
    child.start()
    child.join(timeout=60)
    if child.is_alive():
        child.kill()
        child.join()
        pytest.fail("the forked child hung in its first parallel loop")
    assert child.exitcode == 0
    serial_in_child, positions = queue.get(timeout=10)
    assert serial_in_child
    assert not _engine.serial_after_fork()
    reference = _sim(threads=1)
    reference.advance_frame()
    np.testing.assert_array_equal(positions, np.array(reference.positions()))
