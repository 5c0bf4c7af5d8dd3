#include "muslin/model/material.hpp"

#include <cmath>
#include <map>
#include <sstream>
#include <stdexcept>

namespace muslin {

namespace {

/// Ten times the stiffest woven technical fabric (aramid, ~1e9 Pa): beyond it the step's energy
/// grows without bound at cloth time steps (1e11 Pa gave 4.7e4 J on a 37 g sheet).
constexpr double kMaxYoungsModulus = 1e10;

void check_range(const char* name, double value, double lo, double hi, bool lo_open, const char* unit) {
    const bool ok = std::isfinite(value) && (lo_open ? value > lo : value >= lo) && value <= hi;
    if (!ok) {
        std::ostringstream msg;
        msg << "material " << name << " = " << value << " " << unit << " is outside " << (lo_open ? "(" : "[") << lo
            << ", " << hi << "]: pass a physical value (see muslin.Material.preset for typical fabrics)";
        throw std::invalid_argument(msg.str());
    }
}

// Presets: isotropic averages of the warp/weft measurements collected in shared/FABRICS.md.
// E = (E*h) / h.  Where a quantity was not measured, the assumption is stated.
const std::map<std::string, Material>& presets() {
    static const std::map<std::string, Material> table = {
        // Cotton shirting: rho 0.150 kg/m^2, E*h 2.0e3 N/m (Wang, O'Brien, Ramamoorthi 2011);
        // h 3.2e-4 m, nu 0.24 (Penava et al.); B 1.16e-5 N*m (cotton broadcloth, Matsudaira et al. 2015).
        {"cotton", Material{0.150, 3.2e-4, 2.0e3 / 3.2e-4, 0.24, 1.16e-5, 1e-3}},
        // Denim 11 oz: rho 0.324, E*h mean of 2.05e2 / 1.01e3 N/m (Wang et al. 2011); h ~5e-4 m;
        // nu 0.03 (0.01-0.05 measured); B mean of 1.6e-5 / 2.4e-5 N*m (Feng et al. 2022 bands).
        {"denim", Material{0.324, 5.0e-4, 0.5 * (2.05e2 + 1.01e3) / 5.0e-4, 0.03, 2.0e-5, 1e-3}},
        // Silk / light woven (< 90 g/m^2): rho 0.05, E*h mean of 43 / 171 N/m (proxy, Wang et al. 2011);
        // h 1e-4 m assumed (not measured); nu ~0; B 2.6e-6 N*m (Feng et al. 2022).
        {"silk", Material{0.05, 1.0e-4, 0.5 * (43.0 + 171.0) / 1.0e-4, 0.0, 2.6e-6, 1e-3}},
        // Polyester satin: rho 0.128, E*h 2.0e3 N/m (Wang et al. 2011); h 2.5e-4, nu 0.38 (Penava et al.);
        // B 1.0e-5 N*m (Feng et al. 2022).
        {"satin", Material{0.128, 2.5e-4, 2.0e3 / 2.5e-4, 0.38, 1.0e-5, 1e-3}},
        // Wool suiting: rho 0.235, E*h 2.0e3 N/m (proxy, Wang et al. 2011); h 5.7e-4, nu 0.28 (Penava et al.);
        // B 6.6e-6 N*m (Feng et al. 2022).
        {"wool", Material{0.235, 5.7e-4, 2.0e3 / 5.7e-4, 0.28, 6.6e-6, 1e-3}},
        // Cotton jersey knit: rho 0.187, E*h mean of 17 / 35 N/m at small strain (Wang et al. 2011);
        // h 6e-4 m assumed; nu 0; B mean of 5.8e-6 / 3.6e-6 N*m (Feng et al. 2022).
        {"jersey", Material{0.187, 6.0e-4, 0.5 * (17.0 + 35.0) / 6.0e-4, 0.0, 4.7e-6, 1e-3}},
        // Leather: no measured data found.  rho 0.6 kg/m^2 and B mean of 6.4e-5 / 3.6e-5 N*m are the
        // heaviest-fabric band of Feng et al. 2022; E*h 5e3 N/m, h 1.2e-3 m and nu 0.3 are assumptions.
        {"leather", Material{0.6, 1.2e-3, 5.0e3 / 1.2e-3, 0.3, 5.0e-5, 1e-3}},
    };
    return table;
}

}  // namespace

void Material::validate() const {
    check_range("density_kg_m2", density_kg_m2, 0.0, 100.0, true, "kg/m^2");
    check_range("thickness_m", thickness_m, 0.0, 0.1, true, "m");
    if (!(std::isfinite(youngs_modulus_pa) && youngs_modulus_pa > 0.0 && youngs_modulus_pa <= kMaxYoungsModulus)) {
        std::ostringstream msg;
        msg << "material youngs_modulus_pa = " << youngs_modulus_pa << " Pa is outside (0, " << kMaxYoungsModulus
            << "]: fabrics are about 1e4-1e8 Pa (the presets: 4e4 jersey to 8e6 satin); a stiffer sheet is not cloth, "
               "and its implicit step blows up at cloth time steps";
        throw std::invalid_argument(msg.str());
    }
    if (!(std::isfinite(poisson_ratio) && poisson_ratio >= 0.0 && poisson_ratio < 0.5)) {
        std::ostringstream msg;
        msg << "material poisson_ratio = " << poisson_ratio
            << " is outside [0, 0.5): plane-stress elasticity needs 0 <= nu < 0.5 (fabrics are typically 0-0.4)";
        throw std::invalid_argument(msg.str());
    }
    check_range("bending_stiffness_n_m", bending_stiffness_n_m, 0.0, 10.0, false, "N*m");
    check_range("damping_s", damping_s, 0.0, 10.0, false, "s");
}

Material Material::preset(const std::string& name) {
    const auto& table = presets();
    const auto it = table.find(name);
    if (it == table.end()) {
        std::string names;
        for (const auto& [key, value] : table) names += (names.empty() ? "" : ", ") + key;
        throw std::invalid_argument("unknown material preset '" + name + "': choose one of " + names);
    }
    return it->second;
}

std::vector<std::string> Material::preset_names() {
    std::vector<std::string> names;
    for (const auto& [key, value] : presets()) names.push_back(key);
    return names;
}

}  // namespace muslin
