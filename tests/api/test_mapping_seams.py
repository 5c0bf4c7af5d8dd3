"""Loose edges -> seams (issue 15, bpy-free): loose edges side by side along two panels' boundaries
are one seam, in order along it, side a in the panel of smaller index; edges in faces are no seam."""
import numpy as np

import muslin
from muslin import blender_mapping as bm
from tests.helpers.simhelpers import flat_grid

N = 4


def two_panels():
    va, fa = flat_grid(N, N, 0.3)
    V = np.concatenate([va, va + [0.35, 0.0, 0.0]])
    F = np.concatenate([fa, fa + len(va)])
    right = [j * (N + 1) + N for j in range(N + 1)]
    left = [len(va) + j * (N + 1) for j in range(N + 1)]
    bottom_a = list(range(N + 1))
    bottom_b = [len(va) + i for i in range(N + 1)]
    return V, F, right, left, bottom_a, bottom_b


def test_loose_edges_side_by_side_form_one_ordered_seam(rng):
    V, F, right, left, _, _ = two_panels()
    loose = [(b, a) if k % 2 else (a, b) for k, (a, b) in enumerate(zip(right, left))]  # either direction
    loose = [loose[k] for k in rng.permutation(len(loose))]
    face_edges = [(int(F[0, 0]), int(F[0, 1])), (int(F[3, 1]), int(F[3, 2]))]
    seams = bm.seams_from_loose_edges(loose + face_edges, F, len(V))
    assert len(seams) == 1
    a, b = seams[0]
    assert (a.tolist(), b.tolist()) in ((right, left), (right[::-1], left[::-1]))
    assert len(muslin.Cloth(V, F, seams=seams).seams) == 1  # consistent windings: accepted


def test_two_separate_runs_of_loose_edges_are_two_seams():
    V, F, right, left, bottom_a, bottom_b = two_panels()
    loose = list(zip(right, left)) + list(zip(bottom_a[1:3], bottom_b[1:3]))
    seams = bm.seams_from_loose_edges(loose, F, len(V))
    assert sorted(len(a) for a, _ in seams) == [2, N + 1]
    for a, b in seams:  # side a in panel 0 (the first (N + 1)^2 vertices), side b in panel 1
        assert a.max() < (N + 1) ** 2 <= b.min()


def test_a_mesh_without_loose_edges_has_no_seams():
    V, F, *_ = two_panels()
    assert bm.seams_from_loose_edges(np.zeros((0, 2), np.int64), F, len(V)) == []
    # (0, 1) and (0, N + 2) are edges of the first quad's triangles; (0, 12) is in no face.
    np.testing.assert_array_equal(bm.loose_edges([(0, 1), (N + 2, 0), (0, 12)], F), [[0, 12]])
