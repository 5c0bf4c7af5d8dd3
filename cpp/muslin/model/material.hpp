#pragma once
#include <array>
#include <string>
#include <vector>

namespace muslin {

/// Thin-sheet material in SI units (paper sec. 3.1: linear elasticity, plane stress).
/// Membrane stiffness is E*h (N/m); bending stiffness B is per unit width (N*m).
///
/// Isotropic by default (E, nu).  Orthotropic when warp_stiffness_n_m > 0: warp (E1 h), weft (E2 h)
/// and in-plane shear (G12 h) stiffness in N/m with poisson_ratio read as nu12 (the weft's
/// contraction under warp tension), in the triangle's material frame whose first axis is the warp
/// direction (ClothDesc::warp_direction / uv).  youngs_modulus_pa is then unused by the membrane.
struct Material {
    double density_kg_m2 = 0.15;        ///< areal density, kg/m^2 (lumped into vertex masses)
    double thickness_m = 3.2e-4;        ///< sheet thickness h, m
    double youngs_modulus_pa = 6.25e6;  ///< E, Pa
    double poisson_ratio = 0.24;        ///< nu in [0, 0.5)
    double bending_stiffness_n_m = 1.16e-5;  ///< B, N*m per unit width (N*m^2/m); not nanometres
    double damping_s = 1e-3;            ///< stiffness-proportional (Rayleigh) damping coefficient, s
    double warp_stiffness_n_m = 0.0;    ///< E1*h along warp, N/m; 0: isotropic (E, nu)
    double weft_stiffness_n_m = 0.0;    ///< E2*h along weft, N/m (orthotropic only)
    double shear_stiffness_n_m = 0.0;   ///< G12*h in-plane shear, N/m (orthotropic only)
    /// Largest edge stretch (length - rest) / rest kept after each step; negative: none of its own
    /// (the simulator's strain_limit applies); 0: off for this material.
    double strain_limit = -1.0;
    /// Linear air drag per unit area, N*s/m^3, along the surface normal and in its plane; negative:
    /// none of its own (the simulator's isotropic air_drag applies to both parts).
    double drag_normal_n_s_m3 = -1.0;
    double drag_tangential_n_s_m3 = -1.0;

    bool orthotropic() const { return warp_stiffness_n_m > 0.0; }
    bool has_own_drag() const { return drag_normal_n_s_m3 >= 0.0; }

    /// Plane-stress Lame parameters (Pa).
    double lame_mu() const { return youngs_modulus_pa / (2.0 * (1.0 + poisson_ratio)); }
    double lame_lambda() const { return youngs_modulus_pa * poisson_ratio / (1.0 - poisson_ratio * poisson_ratio); }

    /// Plane-stress stiffness in the material frame, N/m: {Q11, Q12, Q22, G} with the membrane energy
    /// density (1/2)(Q11 e11^2 + 2 Q12 e11 e22 + Q22 e22^2) + 2 G e12^2.  Isotropic: Q11 = Q22 =
    /// (2 mu + lambda) h, Q12 = lambda h, G = mu h.  Orthotropic: Q11 = E1h / d, Q22 = E2h / d,
    /// Q12 = nu12 E2h / d, d = 1 - nu12 nu21, nu21 = nu12 E2 / E1.
    std::array<double, 4> plane_stress_n_m() const;

    /// Throws std::invalid_argument naming the offending field and its valid range.
    void validate() const;

    static Material preset(const std::string& name);
    static std::vector<std::string> preset_names();
};

}  // namespace muslin
