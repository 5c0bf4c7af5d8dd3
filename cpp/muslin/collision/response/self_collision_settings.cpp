#include "muslin/collision/response/self_collision_settings.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace muslin {

void SelfCollisionSettings::validate() const {
    auto fail = [](const std::string& what) { throw std::invalid_argument(what); };
    if (!(std::isfinite(contact_distance_m) && contact_distance_m > 0.0 && contact_distance_m <= 1.0))
        fail("self_contact_distance_m must be in (0, 1] metres (e.g. 0.003); got " + std::to_string(contact_distance_m));
    if (!(ccd_thickness_fraction > 0.0 && ccd_thickness_fraction <= 1.0))
        fail("self ccd_thickness_fraction must be in (0, 1] (e.g. 0.1); got " + std::to_string(ccd_thickness_fraction));
    if (!(repulsion_rate >= 0.0 && repulsion_rate <= 1.0))
        fail("self repulsion_rate must be in [0, 1] (e.g. 0.1); got " + std::to_string(repulsion_rate));
    if (!(penalty_stiffness >= 0.0 && penalty_stiffness <= 1e4))
        fail("self penalty_stiffness must be in [0, 1e4] (e.g. 10; 0 turns the contact springs off); got " +
             std::to_string(penalty_stiffness));
    if (impulse_iterations < 0 || impulse_iterations > 1000)
        fail("self impulse_iterations must be in [0, 1000] (e.g. 4); got " + std::to_string(impulse_iterations));
    if (zone_iterations < 0 || zone_iterations > 1000)
        fail("self zone_iterations must be in [0, 1000] (e.g. 16); got " + std::to_string(zone_iterations));
}

}  // namespace muslin
