"""Cloth meshes that start tangled, for the untangling tests: a sheet sunk into a sphere and a strip
folded back through itself.  Built from analytic shapes, so each case's intersections are known."""
import numpy as np

from muslin.scenes import grid_sheet
from tests.helpers.collider_meshes import icosphere


def sheet_in_sphere(depth_m=0.005, radius_m=0.25, size_m=0.4, n=21, subdivisions=3):
    """A flat horizontal sheet (n x n vertices) whose centre sits depth_m below the top of a sphere
    of radius_m at the origin: a disc of radius ~sqrt(2 R depth) of it is inside.
    Returns (sheet V, sheet F, sphere V, sphere F)."""
    V, F = grid_sheet(size_m, size_m, n, n, origin=(-size_m / 2, -size_m / 2, radius_m - depth_m), plane="xy")
    SV, SF = icosphere(radius_m, subdivisions)
    return V, F, SV, SF


def strip_folded_through_itself(spacing_m=0.01, width_m=0.2, across=11):
    """A strip laid along +x at z = 0, folded back over a 2 cm radius, returning at z = 4 cm and then
    dipping through the lower layer (crossing z = 0 near x = 8.3 cm) to end 2 cm below it: one
    intersection line across the whole width, its tip (~4 cm) on the wrong side."""
    r = 0.02
    pieces = [np.array([[0.0, 0.0], [0.3, 0.0]])]
    angle = np.linspace(-np.pi / 2, np.pi / 2, 40)
    pieces.append(np.column_stack([0.3 + r * np.cos(angle), r + r * np.sin(angle)]))
    pieces.append(np.array([[0.3, 2 * r], [0.15, 2 * r], [0.05, -0.02]]))
    path = np.concatenate(pieces)
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-12])
    path = path[keep]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    count = int(round(s[-1] / spacing_m)) + 1
    t = np.linspace(0.0, s[-1], count)
    xz = np.column_stack([np.interp(t, s, path[:, 0]), np.interp(t, s, path[:, 1])])
    y = np.linspace(0.0, width_m, across)
    V = np.array([[x, yy, z] for yy in y for x, z in xz])
    F = []
    for j in range(across - 1):
        for i in range(count - 1):
            a = j * count + i
            b, c, d = a + 1, a + count + 1, a + count
            F += [(a, b, c), (a, c, d)] if (i + j) % 2 == 0 else [(a, b, d), (b, c, d)]
    return V, np.array(F, np.int32)


def bumpy_sheet_pair(n=41, amplitude_m=0.004, seed=5):
    """Two n x n sheets, 0.4 m square, 2 mm apart and offset (3, 7) mm sideways, each with twelve
    random Gaussian bumps of about amplitude_m: they cross each other in loops and in contours that
    run from one sheet's border to the other's.  Returns the stacked (V, F)."""
    rng = np.random.default_rng(seed)
    A, FA = grid_sheet(0.4, 0.4, n, n, plane="xy")
    B, FB = grid_sheet(0.4, 0.4, n, n, origin=(0.003, 0.007, 0.002), plane="xy")
    for P in (A, B):
        for _ in range(12):
            c, s, h = rng.uniform(0, 0.4, 2), rng.uniform(0.02, 0.06), rng.normal() * amplitude_m
            P[:, 2] += h * np.exp(-((P[:, :2] - c) ** 2).sum(1) / (2 * s * s))
    return np.vstack([A, B]), np.vstack([FA, FB + len(A)])
