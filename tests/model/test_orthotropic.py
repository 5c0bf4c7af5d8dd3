"""Orthotropic co-rotated membrane (issue 12 item 3): warp, weft and shear stiffness set apart.

Against independent references: the isotropic model (an isotropic material written as
orthotropic must give the same energy, forces and stiffness), finite differences of the energy and
of the force, and the textbook off-axis modulus of an orthotropic sheet (a strip stretched along
warp, weft and the 45-degree bias gives E1 h, E2 h and the bias modulus that G12 h sets), on meshes
whose triangles point every way (the result must not depend on the mesh's direction)."""
import math

import numpy as np
import pytest

import muslin
from muslin.scenes import grid_sheet
from tests.helpers.simhelpers import deformed, fd_gradient, fd_jacobian, random_rotation, small_sheet

WARP, WEFT, SHEAR, NU12 = 300.0, 900.0, 40.0, 0.3  # N/m: a denim-like sheet, weft 3x warp, soft shear
ORTHO = muslin.Material(density_kg_m2=0.2, thickness_m=5e-4, poisson_ratio=NU12, bending_stiffness_n_m=0.0,
                        warp_stiffness_n_m=WARP, weft_stiffness_n_m=WEFT, shear_stiffness_n_m=SHEAR)


def engine(V, T, material, **cloth):
    return muslin.Simulator(muslin.Cloth(V, T, material, **cloth), self_collision=False)._engine


def test_isotropic_material_written_as_orthotropic_is_the_isotropic_membrane(rng):
    """E h and mu h as warp = weft and shear, any warp direction: the same energy, forces and
    stiffness as the isotropic path (to rounding), on a randomly deformed sheet."""
    E, nu, h = 2.0e6, 0.3, 4e-4
    iso = muslin.Material(density_kg_m2=0.15, thickness_m=h, youngs_modulus_pa=E, poisson_ratio=nu,
                          bending_stiffness_n_m=0.0)
    as_ortho = muslin.Material(density_kg_m2=0.15, thickness_m=h, youngs_modulus_pa=E, poisson_ratio=nu,
                               bending_stiffness_n_m=0.0, warp_stiffness_n_m=E * h, weft_stiffness_n_m=E * h,
                               shear_stiffness_n_m=iso.lame_mu * h)
    V, T = small_sheet(5)
    a = engine(V, T, iso)
    b = engine(V, T, as_ortho, warp_direction=rng.normal(size=(len(T), 3)))
    x = deformed(V, rng, 0.03)
    assert b.elastic_energy(x) == pytest.approx(a.elastic_energy(x), rel=1e-12)
    fa, fb = a.elastic_forces(x), b.elastic_forces(x)
    np.testing.assert_allclose(fb, fa, rtol=0, atol=1e-12 * np.abs(fa).max())
    Ka, Kb = a.stiffness(x), b.stiffness(x)
    np.testing.assert_allclose(Kb, Ka, rtol=0, atol=1e-11 * np.abs(Ka).max())


def test_orthotropic_force_is_minus_energy_gradient(rng):
    V, T = small_sheet(4)
    e = engine(V, T, ORTHO, warp_direction=[1.0, 2.0, 0.0])
    x = deformed(V, rng, 0.03)
    g = fd_gradient(e.elastic_energy, x)
    np.testing.assert_allclose(e.elastic_forces(x), -g, rtol=1e-5, atol=1e-6 * np.abs(g).max())


def test_orthotropic_rigid_motion_gives_no_force(rng):
    V, T = small_sheet(5)
    e = engine(V, T, ORTHO, warp_direction=[1.0, 1.0, 0.0])
    x = V @ random_rotation(rng).T + np.array([0.2, 0.1, -0.5])
    scale = np.abs(e.elastic_forces(deformed(V, rng))).max()
    assert np.abs(e.elastic_forces(x)).max() < 1e-9 * scale
    assert abs(e.elastic_energy(x)) < 1e-14


def test_orthotropic_stiffness_is_exact_hessian_at_rotated_rest(rng):
    V, T = small_sheet(4)
    e = engine(V, T, ORTHO, warp_direction=[0.3, 1.0, 0.0])
    x = V @ random_rotation(rng).T
    K = e.stiffness(x)
    J = fd_jacobian(e.elastic_forces, x)
    np.testing.assert_allclose(-J, K, atol=1e-5 * np.abs(K).max())


@pytest.mark.parametrize("stretch", [(1.02, 1.01, 0.01), (1.15, 1.05, 0.08)])
def test_out_of_plane_stiffness_of_a_sheared_taut_sheet_is_the_exact_hessian(stretch):
    """A taut flat sheet stretched and sheared off the warp axis (S and the stress do not commute,
    so the tension T solves S T + T S = 2 sigma): the step matrix's out-of-plane block is the exact
    Jacobian of the exact force."""
    sx, sy, shear = stretch
    V, T = small_sheet(4)
    e = engine(V, T, ORTHO, warp_direction=[1.0, 0.4, 0.0])
    F = np.array([[sx, shear, 0.0], [0.0, sy, 0.0], [0.0, 0.0, 1.0]])
    x = V @ F.T
    z = np.arange(2, x.size, 3)
    K = e.stiffness(x)[np.ix_(z, z)]
    J = fd_jacobian(e.elastic_forces, x)[np.ix_(z, z)]
    assert np.abs(K).max() > 0
    np.testing.assert_allclose(K, -J, atol=1e-6 * np.abs(K).max())


def test_orthotropic_stiffness_symmetric_positive_semidefinite(rng):
    """Compressed and stretched triangles alike: the projected tension keeps the matrix SPD."""
    V, T = small_sheet(5)
    e = engine(V, T, ORTHO, warp_direction=[1.0, -0.7, 0.0])
    for scale in (0.02, 0.08):
        K = e.stiffness(deformed(V, rng, scale))
        np.testing.assert_allclose(K, K.T, atol=1e-12 * np.abs(K).max())
        assert np.linalg.eigvalsh(K).min() > -1e-9 * np.abs(K).max()


# --- a strip stretched along warp, weft and bias ---------------------------------------------------

def rotated_sheet(angle: float, n: int = 6):
    """A flat sheet in z = 0 whose grid lines make `angle` with x."""
    V, T = small_sheet(n, size=0.3)
    c, s = math.cos(angle), math.sin(angle)
    return V @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T, T


def uniaxial_stiffness_n_m(e, V, direction: float, strain: float = 1e-4) -> float:
    """E h along `direction` (radians from x) of a sheet under uniaxial stress: the homogeneous
    stretch `strain` along it, the transverse stretch and the shear left free (the energy minimised
    over them exactly: it is quadratic at small strain), then E h = 2 W / (A strain^2)."""
    d = np.array([math.cos(direction), math.sin(direction)])
    q = np.array([-d[1], d[0]])
    area = 0.3 * 0.3

    def energy(t, g):
        # Displacement gradient in the (d, q) frame: axial strain, transverse t, shear g.
        G_load = np.array([[strain, g], [0.0, t]])
        G = np.column_stack([d, q]) @ G_load @ np.vstack([d, q])
        x = V.copy()
        x[:, :2] += V[:, :2] @ G.T
        return e.elastic_energy(x)

    delta = 1e-4
    w0 = energy(0.0, 0.0)
    b = np.array([(energy(delta, 0) - energy(-delta, 0)) / (2 * delta), (energy(0, delta) - energy(0, -delta)) / (2 * delta)])
    H = np.empty((2, 2))
    H[0, 0] = (energy(delta, 0) - 2 * w0 + energy(-delta, 0)) / delta ** 2
    H[1, 1] = (energy(0, delta) - 2 * w0 + energy(0, -delta)) / delta ** 2
    H[0, 1] = H[1, 0] = (energy(delta, delta) - energy(delta, -delta) - energy(-delta, delta)
                         + energy(-delta, -delta)) / (4 * delta ** 2)
    w_min = w0 - 0.5 * b @ np.linalg.solve(H, b)
    return 2 * w_min / (area * strain ** 2)


def bias_modulus(warp, weft, shear, nu12):
    """The off-axis modulus of an orthotropic sheet at 45 degrees (classical laminate theory)."""
    return 1.0 / (0.25 * (1 / warp + 1 / weft + 1 / shear - 2 * nu12 / warp))


@pytest.mark.parametrize("mesh_angle", [0.0, 0.5, math.pi / 4])
def test_strip_stretched_along_warp_weft_and_bias_gives_the_stiffnesses_set(mesh_angle):
    """The warp given as a 3-D direction (30 degrees from x); the mesh's grid at another angle: the
    measured E h along warp, weft and bias are the set ones, whichever way the triangles point."""
    warp_angle = math.radians(30)
    V, T = rotated_sheet(mesh_angle)
    e = engine(V, T, ORTHO, warp_direction=[math.cos(warp_angle), math.sin(warp_angle), 0.0])
    assert uniaxial_stiffness_n_m(e, V, warp_angle) == pytest.approx(WARP, rel=2e-3)
    assert uniaxial_stiffness_n_m(e, V, warp_angle + math.pi / 2) == pytest.approx(WEFT, rel=2e-3)
    bias = uniaxial_stiffness_n_m(e, V, warp_angle + math.pi / 4)
    assert bias == pytest.approx(bias_modulus(WARP, WEFT, SHEAR, NU12), rel=2e-3)
    assert bias < 0.5 * WARP  # the soft shear really shows on the bias


def test_warp_follows_the_uv_layout():
    """uv = the rest positions rotated by -40 degrees: u increases along 40 degrees in 3-D, so the
    warp runs there; per-vertex and per-corner UVs agree."""
    V, T = rotated_sheet(0.2)
    phi = math.radians(40)
    uv = V[:, :2] @ np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
    for layout in (uv, uv[T]):
        e = engine(V, T, ORTHO, uv=layout)
        assert uniaxial_stiffness_n_m(e, V, phi) == pytest.approx(WARP, rel=2e-3)
        assert uniaxial_stiffness_n_m(e, V, phi + math.pi / 2) == pytest.approx(WEFT, rel=2e-3)


def test_default_warp_is_x_projected():
    """No warp given: +X projected into each triangle, for a vertical sheet too."""
    V, T = rotated_sheet(0.7)
    e = engine(V, T, ORTHO)
    assert uniaxial_stiffness_n_m(e, V, 0.0) == pytest.approx(WARP, rel=2e-3)
    # The same sheet stood up in the x-z plane: x still the warp, z (vertical) the weft.
    Vz = V[:, [0, 2, 1]] * np.array([1, -1, 1])
    ez = engine(Vz, T, ORTHO)
    x = Vz.copy()
    x[:, 0] *= 1 + 1e-4
    plain = engine(V, T, ORTHO)
    xs = V.copy()
    xs[:, 0] *= 1 + 1e-4
    assert ez.elastic_energy(x) == pytest.approx(plain.elastic_energy(xs), rel=1e-9)


def test_mesh_rotated_with_its_warp_behaves_the_same(rng):
    """Results depend on the warp, not on how the mesh is laid: a short hanging-sheet run of a
    sheet and of the same sheet rotated in its plane (warp given along the same material axis)
    moves alike, rotated."""
    def run(angle):
        V, T = grid_sheet(0.3, 0.3, 7, 7, plane="xy")
        c, s = math.cos(angle), math.sin(angle)
        R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        V = V @ R.T
        top = np.flatnonzero(np.isclose(V @ R[:, 1], (V @ R[:, 1]).max()))
        cloth = muslin.Cloth(V, T, ORTHO, pinned=top, warp_direction=R @ [1.0, 0.3, 0.0])
        sim = muslin.Simulator(cloth, gravity=(0.0, -9.81, 0.0) @ R.T, self_collision=False)
        for _ in range(6):
            sim.advance_frame()
        return sim.positions(0) @ R  # back in the unrotated frame
    a, b = run(0.0), run(0.9)
    assert np.abs(a[:, 1] - a[:, 1].max()).max() > 0.01  # it really sagged
    np.testing.assert_allclose(b, a, atol=2e-5)


def test_orthotropic_material_validation():
    with pytest.raises(ValueError, match="weft_stiffness_n_m"):
        muslin.Material(warp_stiffness_n_m=100.0, shear_stiffness_n_m=10.0)
    with pytest.raises(ValueError, match="warp_stiffness_n_m is 0"):
        muslin.Material(weft_stiffness_n_m=100.0)
    with pytest.raises(ValueError, match="nu12"):
        muslin.Material(warp_stiffness_n_m=10.0, weft_stiffness_n_m=1000.0, shear_stiffness_n_m=5.0, poisson_ratio=0.45)
    V, T = small_sheet(3)
    with pytest.raises(ValueError, match="warp_direction or uv"):
        muslin.Cloth(V, T, ORTHO, warp_direction=[1, 0, 0], uv=V[:, :2])
    with pytest.raises(ValueError, match="warp_direction"):
        muslin.Cloth(V, T, ORTHO, warp_direction=[[1, 0, 0], [0, 1, 0]])
    with pytest.raises(ValueError, match="uv"):
        muslin.Cloth(V, T, ORTHO, uv=np.zeros((len(V) + 1, 2)))
