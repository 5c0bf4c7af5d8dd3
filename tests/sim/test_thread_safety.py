"""Thread rules (docs/reliability.md): one Simulator refuses a second thread while it is stepped
(ConcurrentUseError, never a corrupted heap), and separate Simulators run in parallel threads."""
import threading

import numpy as np

import muslin
from tests.helpers.simhelpers import small_sheet


def _sim(n=24, threads=2, **kwargs):
    V, T = small_sheet(n, size=0.5)
    return muslin.Simulator(muslin.Cloth(V, T, pinned=[0, n - 1]), threads=threads, **kwargs)


def test_second_thread_on_one_simulator_gets_a_clear_error():
    sim = _sim(substeps=40)
    started, errors = threading.Event(), []

    def long_frame():
        started.set()
        sim.advance_frame()

    worker = threading.Thread(target=long_frame)
    worker.start()
    started.wait()
    # Try until the worker is inside the engine (it holds the simulator for the whole frame).
    while worker.is_alive() and not errors:
        try:
            sim.step()
        except muslin.ConcurrentUseError as error:
            errors.append(str(error))
    worker.join()
    assert errors, "a concurrent step was accepted"
    assert "in use by another thread" in errors[0] and "one thread at a time" in errors[0]
    assert isinstance(muslin.ConcurrentUseError("x"), RuntimeError)
    # The refused call changed nothing; the simulator is usable again from any one thread.
    sim.advance_frame()
    assert np.isfinite(sim.positions()).all()


def test_hammering_one_simulator_from_two_threads_never_corrupts_it():
    sim = _sim(n=16)
    refused = []

    def worker():
        for _ in range(40):
            for call in (sim.step, sim.state, sim.kinetic_energy):
                try:
                    call()
                except muslin.ConcurrentUseError:
                    refused.append(1)

    threads = [threading.Thread(target=worker) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert np.isfinite(sim.positions()).all()
    assert sim.step_count + 0 <= 80


def test_separate_simulators_in_two_threads_match_serial_runs():
    def run(sim, out, key):
        for _ in range(3):
            sim.advance_frame()
        out[key] = np.array(sim.positions())

    serial = {}
    run(_sim(threads=1), serial, "a")
    parallel = {}
    workers = [threading.Thread(target=run, args=(_sim(threads=2), parallel, k)) for k in ("a", "b")]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    np.testing.assert_array_equal(parallel["a"], serial["a"])
    np.testing.assert_array_equal(parallel["b"], serial["a"])
