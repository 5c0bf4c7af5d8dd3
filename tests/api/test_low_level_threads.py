"""Thread rules for the engine's low-level objects (docs/reliability.md): a k-DOP hierarchy, a
WorkEstimate and an AMG hierarchy shared by two Python threads take turns, so every call returns
what it returns when called alone, and nothing corrupts the heap.

The hammering runs in a child interpreter: a race in these objects used to end in a double free
or a segfault, which must fail this test rather than take pytest down with it."""
import subprocess
import sys
import textwrap

HAMMER = textwrap.dedent("""
    import threading
    import numpy as np
    import muslin
    from muslin import _engine as E
    from muslin.scenes import grid_sheet
    from tests.helpers.collision_reference import folded_cloth

    rng = np.random.default_rng(7)
    X, T = folded_cloth(24, rng)
    # One shape for every thread: calls interleave in any order, so only a race inside a call
    # can change an answer.
    shape = X + 0.02 * np.sin(3 * X[:, [1, 2, 0]])
    bvh, estimate = E.KDopBvh(X, T), E.WorkEstimate()
    primitives = E.MeshPrimitives(T)

    def pairs_of(shape, tree, est):
        tree.refit(shape, margin_m=0.01, threads=2)
        pairs, _ = E.candidate_pairs_self(tree, est, threads=2)
        contacts = E.detect_self_contacts(primitives, tree, shape, 0.01, "proximity", est, threads=2)
        return pairs, len(contacts["vt"]["distance"]) + len(contacts["ee"]["edge_a"])

    V, F = grid_sheet(1.0, 1.0, 24, 24, plane="xy")
    sim = muslin.Simulator(muslin.Cloth(V, F, "cotton", pinned=[0, 23]), substeps=1)
    for _ in range(3):
        sim.step()
    A, b, free = sim._engine.system()
    x_user = sim.positions()
    amg = E.AmgPreconditioner(A, list(free), x_user, single_precision=True)
    residuals = [b * (1.0 + 0.1 * k) for k in range(4)]

    # The answers of each call made alone, each on its own fresh objects.
    alone_pairs = pairs_of(shape, E.KDopBvh(X, T), E.WorkEstimate())
    alone_z = [amg.apply(r, threads=2) for r in residuals]

    failures = []
    def hammer(offset):
        for i in range(60):
            k = (i + offset) % 4
            pairs, contacts = pairs_of(shape, bvh, estimate)
            if not (np.array_equal(pairs, alone_pairs[0]) and contacts == alone_pairs[1]):
                failures.append(("bvh", k))
            if i % 3 == 0:
                amg.refresh(A, threads=2)
            if not np.array_equal(amg.apply(residuals[k], threads=2), alone_z[k]):
                failures.append(("amg", k))
            amg.level_dense(1)

    threads = [threading.Thread(target=hammer, args=(o,)) for o in (0, 1, 2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    print("FAILURES", failures[:5], len(failures))
    assert not failures
    print("OK")
""")


def test_shared_bvh_estimate_and_amg_take_turns_across_python_threads():
    result = subprocess.run([sys.executable, "-c", HAMMER], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0 and "OK" in result.stdout, (
        f"exit {result.returncode}\nstdout:\n{result.stdout[-2000:]}\nstderr:\n{result.stderr[-3000:]}")
