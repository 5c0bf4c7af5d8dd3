"""The Cusick bench's measurement (muslin.bench.cusick: outline, drape coefficient, fold count)
against shapes whose drape coefficient is known exactly, with no simulation: a rigid flat disc
(DC 100%), a limp cloth hanging straight down from the pedestal's rim (DC 0%), and a disc whose
outside is mapped onto a star-shaped outline r(t) = a + b cos(N t) (DC from its exact area
pi (a^2 + b^2 / 2), N folds)."""

import math

import numpy as np
import pytest

from muslin.bench.cusick import DISC_RADIUS_M, PEDESTAL_RADIUS_M, disc_mesh, drape_coefficient, fold_count, outline

R, RP = DISC_RADIUS_M, PEDESTAL_RADIUS_M


def exact_dc(shadow_area: float) -> float:
    return 100.0 * (shadow_area - math.pi * RP ** 2) / (math.pi * R ** 2 - math.pi * RP ** 2)


def polar(V):
    return np.linalg.norm(V[:, :2], axis=1), np.arctan2(V[:, 1], V[:, 0])


@pytest.mark.parametrize("spacing", [0.01, 0.005])
def test_a_rigid_flat_disc_drapes_at_100_percent(spacing):
    V, T = disc_mesh(spacing=spacing)
    radius = outline(V, T)
    assert np.abs(radius - R).max() < 1e-3 * R                         # the outline is the cut circle
    assert 100.0 * drape_coefficient(radius) == pytest.approx(100.0, abs=0.2)
    assert fold_count(radius) == 0


def test_a_limp_cloth_hanging_straight_down_from_the_rim_drapes_at_0_percent():
    V, T = disc_mesh()
    r, t = polar(V)
    outside = r > RP
    hung = V.copy()
    hung[outside, 0], hung[outside, 1] = RP * np.cos(t[outside]), RP * np.sin(t[outside])
    hung[outside, 2] = -(r[outside] - RP)
    assert 100.0 * drape_coefficient(outline(hung, T)) == pytest.approx(0.0, abs=0.5)


@pytest.mark.parametrize("folds, a, b", [(6, 0.12, 0.02), (9, 0.13, 0.012), (4, 0.105, 0.01)])
def test_a_star_shaped_outline_gives_its_exact_area_and_its_folds(folds, a, b):
    V, T = disc_mesh(spacing=0.005)
    r, t = polar(V)
    outside = r > RP
    s = (r[outside] - RP) / (R - RP)                                   # 0 at the rim, 1 at the edge
    edge = a + b * np.cos(folds * t[outside])
    new_r = RP + s * (edge - RP)
    shaped = V.copy()
    shaped[outside, 0], shaped[outside, 1] = new_r * np.cos(t[outside]), new_r * np.sin(t[outside])
    radius = outline(shaped, T)
    area = math.pi * (a ** 2 + b ** 2 / 2)
    assert 100.0 * drape_coefficient(radius) == pytest.approx(exact_dc(area), abs=0.5)
    assert fold_count(radius) == folds


def test_the_disc_is_meshed_finer_than_two_thirds_of_the_material_s_bending_length():
    import muslin
    from muslin.bench.cusick import bending_length, resolving_spacing
    from muslin.bench.fidelity import CUSICK_TEST_BENDING, cusick_material

    for name in muslin.material_presets() + list(CUSICK_TEST_BENDING):
        material = cusick_material(name)
        material = muslin.Material.preset(material) if isinstance(material, str) else material
        length = bending_length(material)
        assert length == pytest.approx((material.bending_stiffness_n_m / (material.density_kg_m2 * 9.81)) ** (1 / 3))
        spacing = resolving_spacing(material)
        assert spacing in (0.01, 0.005) and (spacing <= 2 * length / 3 or spacing == 0.005), name
        assert spacing == 0.01 or 0.01 > 2 * length / 3, name            # the coarser mesh where it resolves
    faille = cusick_material("faille-like")
    assert resolving_spacing(faille) == 0.005 and resolving_spacing(muslin.Material.preset("cotton")) == 0.01
