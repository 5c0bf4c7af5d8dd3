"""The paper's scenes (sec. 6.1) as geometry: closed outward body, dress clear of it, ribbon above the planes."""
import numpy as np
import pytest

from muslin import scenes


def edge_counts(triangles):
    e = np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0, return_counts=True)[1]


def signed_volume(v, t):
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    return np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6


@pytest.mark.parametrize("target", [27000, 800])
def test_mannequin_is_closed_outward_and_body_sized(target):
    m = scenes.mannequin(target)
    v, t = m["vertices"], m["triangles"]
    assert abs(len(v) - target) < 0.02 * target + 10 and t.dtype == np.int32
    assert (edge_counts(t) == 2).all()  # closed, manifold
    directed = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    assert len(np.unique(directed, axis=0)) == len(directed)  # consistently oriented
    assert 0.05 < signed_volume(v, t) < 0.1  # outward normals, a body's volume in m^3
    assert v[:, 2].min() == pytest.approx(0.0) and v[:, 2].max() == pytest.approx(1.7, abs=0.01)
    assert abs(v[:, :2].mean(axis=0)).max() < 1e-3
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    assert (np.linalg.norm(np.cross(b - a, c - a), axis=1) > 0).all()  # no degenerate triangles


def test_dress_surrounds_the_body_with_clearance():
    body = scenes.mannequin(5000)
    d = scenes.dress(body, 1500)
    v, t = d["vertices"], d["triangles"]
    assert abs(len(v) - 1500) < 100 and len(d["pinned"]) == 0
    counts = edge_counts(t)
    assert set(counts) == {1, 2} and (counts == 1).sum() == 2 * d["segments"]  # an open tube: hem and top
    assert v[:, 2].min() == pytest.approx(0.40) and v[:, 2].max() == pytest.approx(1.40)
    bv = body["vertices"]
    nearest = min(np.linalg.norm(v[k:k + 100, None] - bv[None], axis=2).min() for k in range(0, len(v), 100))
    assert 0.02 < nearest < 0.05


def test_ribbon_planes_layout():
    s = scenes.ribbon_planes()
    v = s["vertices"]
    assert len(v) == 4147 and len(s["pinned"]) == 0
    assert np.ptp(v[:, 0]) == pytest.approx(0.05) and np.ptp(v[:, 2]) == pytest.approx(2.0)
    names = [c["name"] for c in s["colliders"]]
    assert names == ["plane_1", "plane_2", "floor"]
    plane_1 = s["colliders"][0]["vertices"]
    assert v[:, 2].min() > plane_1[:, 2].max()  # starts above everything


def test_sheet_over_mannequin_layout():
    s = scenes.sheet_over_mannequin(21, body_vertices=3000)
    v, body = s["vertices"], s["colliders"][0]["vertices"]
    assert len(v) == 21 * 21 and len(s["pinned"]) == 0 and s["colliders"][0]["name"] == "mannequin"
    assert np.ptp(v[:, 0]) == pytest.approx(0.8) and np.ptp(v[:, 1]) == pytest.approx(0.8)
    assert np.ptp(v[:, 2]) == 0.0 and v[0, 2] == pytest.approx(body[:, 2].max() + 0.05)  # flat, 5 cm above
    assert v[:, :2].mean(0) == pytest.approx(body[:, :2].mean(0))  # centred over the body
    with pytest.raises(ValueError, match="resolution"):
        scenes.sheet_over_mannequin(1)


def test_ribbon_on_slope_layout():
    s = scenes.ribbon_on_slope()
    v = s["vertices"]
    assert len(v) == 11 * 377 and len(s["pinned"]) == 0
    assert np.ptp(v[:, 0]) == pytest.approx(0.05) and np.ptp(v[:, 2]) == pytest.approx(2.0)
    assert [c["name"] for c in s["colliders"]] == ["slope", "floor"]
    assert v[:, 2].min() > s["colliders"][0]["vertices"][:, 2].max()  # starts above everything
    assert len(scenes.ribbon_on_slope(190)["vertices"]) == 11 * 190
    with pytest.raises(ValueError, match="rows"):
        scenes.ribbon_on_slope(1)
