"""Rest-close pairs are treated alike in every self-collision stage: a sheet split into two halves
with duplicate (unwelded) vertices along the seam moves like the welded sheet, and no impact zone
forms step after step between features that touch in the rest shape."""
import numpy as np

import muslin
from tests.helpers.simhelpers import small_sheet

N = 9  # vertices per side


def _split(vertices, triangles, n=N):
    """The sheet cut along its middle column: the right half gets its own copy of that column."""
    column = np.arange(len(vertices)) % n
    seam = np.flatnonzero(column == n // 2)
    remap = np.arange(len(vertices))
    remap[seam] = len(vertices) + np.arange(len(seam))
    right = column[triangles].mean(axis=1) > n // 2
    tris = triangles.copy()
    tris[right] = remap[triangles[right]]
    return np.vstack([vertices, vertices[seam]]), tris


def _run(vertices, triangles, frames=8):
    # Pinned at two corners of one edge, one on each half, so each half hangs from its own corner.
    sim = muslin.Simulator(muslin.Cloth(vertices, triangles, pinned=[0, N - 1]), substeps=10)
    for _ in range(frames):
        sim.advance_frame()
    return np.array(sim.positions()), sim.stats()


def test_split_sheet_falls_like_the_welded_one():
    V, T = small_sheet(N, size=0.4)
    welded, welded_stats = _run(V, T)
    SV, ST = _split(V, T)
    assert len(SV) == len(V) + N
    split, split_stats = _run(SV, ST)
    drop_welded = V[:, 2].mean() - welded[:, 2].mean()
    drop_split = V[:, 2].mean() - split[: len(V), 2].mean()
    assert drop_welded > 0.02
    # The two halves hang from their own corners; the fall is the welded sheet's, within 25 %.
    assert abs(drop_split - drop_welded) < 0.25 * drop_welded, (drop_split, drop_welded)
    # Touching at rest is not an impact: no rigid zone, no frozen vertex, step after step.
    assert split_stats["total_impact_zones"] == 0
    assert split_stats["total_self_frozen"] == 0
    assert split_stats["total_self_impacts"] <= welded_stats["total_self_impacts"] + 10
