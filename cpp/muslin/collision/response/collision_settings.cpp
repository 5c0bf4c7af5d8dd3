#include "muslin/collision/response/collision_settings.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace muslin {

void CollisionSettings::validate() const {
    auto fail = [](const std::string& what) { throw std::invalid_argument(what); };
    if (!(std::isfinite(penalty_stiffness) && penalty_stiffness > 0.0 && penalty_stiffness <= 1e6))
        fail("collision penalty_stiffness must be in (0, 1e6] (units of m / h^2, e.g. 1); got " + std::to_string(penalty_stiffness));
    if (!(std::isfinite(stick_damping) && stick_damping > 0.0 && stick_damping <= 1e9))
        fail("collision stick_damping must be in (0, 1e9] (units of m / h, e.g. 1000); got " + std::to_string(stick_damping));
    if (!(ccd_thickness_fraction > 0.0 && ccd_thickness_fraction <= 1.0))
        fail("collision ccd_thickness_fraction must be in (0, 1] (e.g. 0.1); got " + std::to_string(ccd_thickness_fraction));
    if (impulse_iterations < 1 || impulse_iterations > 1000)
        fail("collision impulse_iterations must be in [1, 1000] (e.g. 4); got " + std::to_string(impulse_iterations));
}

}  // namespace muslin
