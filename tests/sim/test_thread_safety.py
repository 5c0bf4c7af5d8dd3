"""Thread rules (docs/reliability.md): one Simulator refuses a second thread while it is stepped
(ConcurrentUseError, never a corrupted heap), and separate Simulators run in parallel threads."""
import threading
import time

import numpy as np

import muslin
from tests.helpers.simhelpers import small_sheet


def _sim(n=16, threads=1, **kwargs):
    V, T = small_sheet(n, size=0.5)
    return muslin.Simulator(muslin.Cloth(V, T, pinned=[0, n - 1]), threads=threads, **kwargs)


def test_second_thread_on_one_simulator_gets_a_clear_error():
    sim = _sim(substeps=40)
    done, refused = threading.Event(), []

    def long_frame():
        # Retried if the main thread happens to be inside first: one of the two must be refused.
        while True:
            try:
                sim.advance_frame()
                break
            except muslin.ConcurrentUseError as error:
                refused.append(str(error))
        done.set()

    worker = threading.Thread(target=long_frame)
    worker.start()
    while not done.is_set() and not refused:
        try:
            sim.step()
        except muslin.ConcurrentUseError as error:
            refused.append(str(error))
        time.sleep(0.001)
    worker.join()
    assert refused, "a concurrent call was accepted"
    assert "in use by another thread" in refused[0] and "one thread at a time" in refused[0]
    assert isinstance(muslin.ConcurrentUseError("x"), RuntimeError)
    # A refused call changed nothing; the simulator is usable again from any one thread.
    sim.advance_frame()
    assert np.isfinite(sim.positions()).all()


def test_hammering_one_simulator_from_two_threads_never_corrupts_it():
    sim = _sim(n=10)
    calls = []

    def worker():
        for _ in range(30):
            for call in (sim.step, sim.state, sim.kinetic_energy):
                try:
                    call()
                    calls.append(call.__name__)
                except muslin.ConcurrentUseError:
                    pass

    threads = [threading.Thread(target=worker) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert np.isfinite(sim.positions()).all()
    assert sim.step_count == calls.count("step")


def test_separate_simulators_in_two_threads_match_serial_runs():
    def run(sim, out, key):
        for _ in range(2):
            sim.advance_frame()
        out[key] = np.array(sim.positions())

    serial = {}
    run(_sim(), serial, "a")
    parallel = {}
    workers = [threading.Thread(target=run, args=(_sim(threads=t), parallel, k)) for k, t in (("a", 1), ("b", 2))]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    np.testing.assert_array_equal(parallel["a"], serial["a"])
    np.testing.assert_array_equal(parallel["b"], serial["a"])
