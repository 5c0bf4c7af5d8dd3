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

/// An orthotropic preset: warp / weft / shear stiffness in N/m (E*h, G*h) and a strain limit; E is
/// set to the warp's (E1 = E1h / h) for display only (the orthotropic membrane does not use it).
Material orthotropic(double density, double thickness, double warp, double weft, double shear, double nu12,
                     double bending, double strain_limit) {
    Material m{density, thickness, warp / thickness, nu12, bending, 1e-3};
    m.warp_stiffness_n_m = warp;
    m.weft_stiffness_n_m = weft;
    m.shear_stiffness_n_m = shear;
    m.strain_limit = strain_limit;
    return m;
}

// Presets (issue 12 items 3-4): the warp / weft / shear measurements collected in shared/FABRICS.md,
// an orthotropic membrane each, and a strain limit: 10% for wovens, 20% for the knit (jersey
// stiffens 3-10x by 17% stretch), 5% for leather (assumed).  Not 3% for wovens: the limit acts on
// every mesh edge, and diagonal edges measure shear too (which wovens drape with, G*h ~ 20-100 N/m);
// a cotton sheet pinned at two corners needs 5.4% edge strain at the pins, and a 3% limit held it
// in a period-2 oscillation of the step (2 cm/s for ever, docs/materials.md).
const std::map<std::string, Material>& presets() {
    static const std::map<std::string, Material> table = {
        // Cotton shirting: rho 0.150 kg/m^2, E*h 2.0e3 / 2.0e3 N/m, G*h 1.0e2 N/m (Wang, O'Brien,
        // Ramamoorthi 2011); h 3.2e-4 m, nu 0.24 (Penava et al.); B 1.16e-5 N*m (cotton broadcloth,
        // Matsudaira et al. 2015).
        {"cotton", orthotropic(0.150, 3.2e-4, 2.0e3, 2.0e3, 1.0e2, 0.24, 1.16e-5, 0.10)},
        // Denim 11 oz: rho 0.324, E*h 2.05e2 / 1.01e3 N/m, G*h 53 N/m (Wang et al. 2011); h ~5e-4 m;
        // nu 0.03 (0.01-0.05 measured); B mean of 1.6e-5 / 2.4e-5 N*m (Feng et al. 2022 bands).
        {"denim", orthotropic(0.324, 5.0e-4, 2.05e2, 1.01e3, 53.0, 0.03, 2.0e-5, 0.10)},
        // Silk / light woven (< 90 g/m^2): rho 0.05, E*h 43 / 171 N/m, G*h 14 N/m (proxy, Wang et al.
        // 2011); h 1e-4 m assumed (not measured); nu ~0; B 2.6e-6 N*m (Feng et al. 2022).
        {"silk", orthotropic(0.05, 1.0e-4, 43.0, 171.0, 14.0, 0.0, 2.6e-6, 0.10)},
        // Polyester satin: rho 0.128, E*h 2.0e3 / 2.0e3 N/m, G*h 19 N/m (Wang et al. 2011); h 2.5e-4,
        // nu 0.38 (Penava et al.); B 1.0e-5 N*m (Feng et al. 2022).
        {"satin", orthotropic(0.128, 2.5e-4, 2.0e3, 2.0e3, 19.0, 0.38, 1.0e-5, 0.10)},
        // Wool suiting: rho 0.235, E*h 2.0e3 N/m and G*h 1.0e2 N/m (proxy, Wang et al. 2011); h 5.7e-4,
        // nu 0.28 (Penava et al.); B 6.6e-6 N*m (Feng et al. 2022).
        {"wool", orthotropic(0.235, 5.7e-4, 2.0e3, 2.0e3, 1.0e2, 0.28, 6.6e-6, 0.10)},
        // Cotton jersey knit: rho 0.187, E*h 17 / 35 N/m at small strain, G*h 37 N/m (Wang et al.
        // 2011); h 6e-4 m assumed; nu 0; B mean of 5.8e-6 / 3.6e-6 N*m (Feng et al. 2022).
        {"jersey", orthotropic(0.187, 6.0e-4, 17.0, 35.0, 37.0, 0.0, 4.7e-6, 0.20)},
        // Leather: no measured data found.  rho 0.6 kg/m^2 and B mean of 6.4e-5 / 3.6e-5 N*m are the
        // heaviest-fabric band of Feng et al. 2022; isotropic E*h 5e3 N/m, h 1.2e-3 m, nu 0.3 and the
        // 5% strain limit are assumptions.
        {"leather", [] {
             Material m{0.6, 1.2e-3, 5.0e3 / 1.2e-3, 0.3, 5.0e-5, 1e-3};
             m.strain_limit = 0.05;
             return m;
         }()},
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
    if (!(std::isfinite(warp_stiffness_n_m) && warp_stiffness_n_m >= 0.0 && warp_stiffness_n_m <= kMaxYoungsModulus * thickness_m)) {
        std::ostringstream msg;
        msg << "material warp_stiffness_n_m = " << warp_stiffness_n_m
            << " N/m is outside [0, " << kMaxYoungsModulus * thickness_m
            << "]: pass E*h along the warp in N/m (wovens ~1e2-1e4), or 0 for an isotropic material (E, nu)";
        throw std::invalid_argument(msg.str());
    }
    if (orthotropic()) {
        const double hi = kMaxYoungsModulus * thickness_m;
        check_range("weft_stiffness_n_m", weft_stiffness_n_m, 0.0, hi, true,
                    "N/m (an orthotropic material, warp_stiffness_n_m > 0, needs E*h along the weft too)");
        check_range("shear_stiffness_n_m", shear_stiffness_n_m, 0.0, hi, true,
                    "N/m (an orthotropic material, warp_stiffness_n_m > 0, needs its in-plane shear G*h too)");
        // Positive definite plane-stress stiffness: nu12 nu21 = nu12^2 E2 / E1 < 1.
        const double nu21 = poisson_ratio * weft_stiffness_n_m / warp_stiffness_n_m;
        if (!(poisson_ratio * nu21 < 1.0)) {
            std::ostringstream msg;
            msg << "material poisson_ratio = " << poisson_ratio << " with weft/warp stiffness "
                << weft_stiffness_n_m / warp_stiffness_n_m
                << " gives nu12 * nu21 >= 1 (no stable orthotropic sheet): lower poisson_ratio below "
                << std::sqrt(warp_stiffness_n_m / weft_stiffness_n_m);
            throw std::invalid_argument(msg.str());
        }
    } else if (weft_stiffness_n_m != 0.0 || shear_stiffness_n_m != 0.0) {
        throw std::invalid_argument(
            "material weft_stiffness_n_m / shear_stiffness_n_m are set but warp_stiffness_n_m is 0: set all three "
            "for an orthotropic membrane, or none for an isotropic one (E, nu)");
    }
    if (!(std::isfinite(strain_limit) && strain_limit <= 10.0))
        throw std::invalid_argument("material strain_limit = " + std::to_string(strain_limit) +
                                    " is outside [0, 10] (a stretch fraction: 0.03 keeps edges within 103% of their "
                                    "rest length, 0 turns it off), or negative for the simulator's");
    const bool own_normal = drag_normal_n_s_m3 >= 0.0, own_tangential = drag_tangential_n_s_m3 >= 0.0;
    if (own_normal != own_tangential)
        throw std::invalid_argument("material drag_normal_n_s_m3 and drag_tangential_n_s_m3: set both (N*s/m^3, "
                                    "e.g. 0.5 and 0.05) or neither (negative: the simulator's air_drag)");
    if (own_normal) {
        check_range("drag_normal_n_s_m3", drag_normal_n_s_m3, 0.0, 1e4, false, "N*s/m^3");
        check_range("drag_tangential_n_s_m3", drag_tangential_n_s_m3, 0.0, 1e4, false, "N*s/m^3");
    } else if (!std::isfinite(drag_normal_n_s_m3) || !std::isfinite(drag_tangential_n_s_m3)) {
        throw std::invalid_argument("material drag coefficients must be finite (negative: the simulator's air_drag)");
    }
}

std::array<double, 4> Material::plane_stress_n_m() const {
    if (!orthotropic()) {
        const double h = thickness_m;
        return {(2.0 * lame_mu() + lame_lambda()) * h, lame_lambda() * h, (2.0 * lame_mu() + lame_lambda()) * h,
                lame_mu() * h};
    }
    const double nu12 = poisson_ratio, nu21 = poisson_ratio * weft_stiffness_n_m / warp_stiffness_n_m;
    const double d = 1.0 - nu12 * nu21;
    return {warp_stiffness_n_m / d, nu12 * weft_stiffness_n_m / d, weft_stiffness_n_m / d, shear_stiffness_n_m};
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
