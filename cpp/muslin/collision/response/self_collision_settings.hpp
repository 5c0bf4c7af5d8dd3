#pragma once
#include "muslin/collision/broad_phase/traversal_settings.hpp"
#include "muslin/common/fields.hpp"

namespace muslin {

/// Controls of the cloth-cloth (self and cloth-vs-cloth) response, after Bridson, Fedkiw, Anderson
/// 2002 (BFA02) sec. 7.2-7.4.  On by default, so no cloth-cloth crossing survives a step; the
/// fail-safe can rigidify or freeze small parts of the cloth for a step in heavily crumpled scenes
/// (counted in StepStats: impact_zones, self_frozen).  Turn it off for cloth that cannot touch
/// itself, to save the time.  repulsion_rate is BFA02's spring-like push (sec. 7.2): a pair inside
/// the contact distance gets at least the separating normal velocity repulsion_rate * overlap / h.
#define MUSLIN_SELF_COLLISION_SETTINGS_FIELDS(X)                                                               \
    X(bool, enabled, true, "cloth-cloth response on")                                                          \
    X(double, contact_distance_m, 0.003, "proximity within this distance (metres) is repelled before the solve") \
    X(double, ccd_thickness_fraction, 0.1, "CCD thickness as a fraction of contact_distance_m")                \
    X(double, repulsion_rate, 0.1, "fraction of the overlap a repelled pair closes per step")                  \
    X(double, penalty_stiffness, 10.0, "contact spring per cloth-cloth proximity pair, in units of its effective mass / h^2 (0: off)") \
    X(int, impulse_iterations, 4, "CCD passes of stopping impulses before the rigid impact zones")             \
    X(int, zone_iterations, 16, "rigid impact zone passes before the final freeze to x0")                     \
    X(bool, proximity_by_approach, true,                                                                      \
      "test each pair against the landing band only as far as its vertices can approach over the step")       \
    X(bool, curvature_culling, true,                                                                          \
      "skip regions of the cloth that cannot touch themselves (flat disks: normal cones and contours)")        \
    X(TraversalSettings, traversal, TraversalSettings(), "split strategy, seed and work threshold of the BVH traversals")

struct SelfCollisionSettings {
    MUSLIN_FIELDS(SelfCollisionSettings, MUSLIN_SELF_COLLISION_SETTINGS_FIELDS)

    /// Throws std::invalid_argument naming the setting and a sensible range.
    void validate() const;
};

}  // namespace muslin
