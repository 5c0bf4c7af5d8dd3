#pragma once
#include <string>
#include <vector>

namespace muslin {

/// Isotropic thin-sheet material in SI units (paper sec. 3.1: linear elasticity, plane stress).
/// Membrane stiffness is E*h (N/m); bending stiffness B is per unit width (N*m).
struct Material {
    double density_kg_m2 = 0.15;        ///< areal density, kg/m^2 (lumped into vertex masses)
    double thickness_m = 3.2e-4;        ///< sheet thickness h, m
    double youngs_modulus_pa = 6.25e6;  ///< E, Pa
    double poisson_ratio = 0.24;        ///< nu in [0, 0.5)
    double bending_stiffness_n_m = 1.16e-5;  ///< B, N*m per unit width (N*m^2/m); not nanometres
    double damping_s = 1e-3;            ///< stiffness-proportional (Rayleigh) damping coefficient, s

    /// Plane-stress Lame parameters (Pa).
    double lame_mu() const { return youngs_modulus_pa / (2.0 * (1.0 + poisson_ratio)); }
    double lame_lambda() const { return youngs_modulus_pa * poisson_ratio / (1.0 - poisson_ratio * poisson_ratio); }

    /// Throws std::invalid_argument naming the offending field and its valid range.
    void validate() const;

    static Material preset(const std::string& name);
    static std::vector<std::string> preset_names();
};

}  // namespace muslin
