"""Shared helpers for the engine tests: small meshes and finite-difference references."""
import math

import numpy as np

import muslin
from muslin.scenes import grid_sheet


def small_sheet(n=5, size=0.3, plane="xy"):
    """A small flat sheet (n x n vertices) for derivative and solver checks."""
    return grid_sheet(size, size, n, n, plane=plane)


def make_sim(vertices, triangles, material="cotton", pinned=None, **kwargs):
    return muslin.Simulator(muslin.Cloth(vertices, triangles, material, pinned=pinned), **kwargs)


def deformed(rest, rng, scale=0.02):
    return rest + scale * rng.normal(size=rest.shape)


def random_rotation(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def fd_gradient(energy, x, eps=1e-7):
    """Central differences of a scalar function of an (n, 3) array."""
    g = np.zeros_like(x)
    for k in range(x.size):
        xp, xm = x.copy(), x.copy()
        xp.flat[k] += eps
        xm.flat[k] -= eps
        g.flat[k] = (energy(xp) - energy(xm)) / (2 * eps)
    return g


def fd_jacobian(force, x, eps=1e-7):
    """Central differences of an (n, 3)-valued function: (3n, 3n) Jacobian."""
    J = np.zeros((x.size, x.size))
    for k in range(x.size):
        xp, xm = x.copy(), x.copy()
        xp.flat[k] += eps
        xm.flat[k] -= eps
        J[:, k] = (force(xp) - force(xm)).ravel() / (2 * eps)
    return J


def flat_grid(nx: int = 4, ny: int = 4, size: float = 1.0):
    """(vertices, triangles) of a flat nx x ny quad grid in z = 0, triangulated."""
    xs, ys = np.meshgrid(np.linspace(0, size, nx + 1), np.linspace(0, size, ny + 1))
    vertices = np.column_stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)])
    tris = []
    for j in range(ny):
        for i in range(nx):
            a = j * (nx + 1) + i
            b, c, d = a + 1, a + nx + 2, a + nx + 1
            tris += [(a, b, c), (a, c, d)]
    return vertices, np.array(tris, dtype=np.int32)


def transform(angle_z: float = 0.7, translation=(1.0, -2.0, 3.0), scale=(2.0, 0.5, 1.5)) -> np.ndarray:
    """A 4 x 4 affine map: scale, then rotate by angle_z about z, then translate."""
    c, s = math.cos(angle_z), math.sin(angle_z)
    m = np.eye(4)
    m[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.diag(scale)
    m[:3, 3] = translation
    return m


def isotropic_cotton():
    """The cotton preset as it was before issue 12: isotropic E*h 2e3 N/m, nu 0.24 (so in-plane shear
    G*h = 806 N/m), no strain limit of its own.  For tests of other features (contact continuity, the
    tension stiffness) whose outcome "at rest within 2-7 s" the measured, 8x softer shear of today's
    orthotropic cotton (G*h 100 N/m, lightly damped) reaches only later: see docs/materials.md."""
    return muslin.Material(density_kg_m2=0.150, thickness_m=3.2e-4, youngs_modulus_pa=2.0e3 / 3.2e-4,
                           poisson_ratio=0.24, bending_stiffness_n_m=1.16e-5, damping_s=1e-3)


def sliding_acceleration(displacement, frame_s, settle_frames=3):
    """The constant acceleration of a body whose displacement after each frame is `displacement`:
    twice the leading coefficient of a quadratic fitted to it after the first `settle_frames`
    (while a sheet laid on a surface sinks into its contact layer).  Implicit Euler under a
    constant acceleration a moves a (t^2 + h t) / 2, exactly quadratic in t, so the fit returns a
    itself at any step h; the kinematic 2 s / t^2 reads a (1 + h / t), 1.9% high after 18 frames of
    3 steps."""
    s = np.asarray(displacement, np.float64)
    t = frame_s * np.arange(1, len(s) + 1)
    return 2.0 * np.polyfit(t[settle_frames:], s[settle_frames:], 2)[0]
