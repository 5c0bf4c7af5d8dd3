#pragma once
#include "muslin/collision/broad_phase/traversal_settings.hpp"
#include "muslin/common/fields.hpp"

namespace muslin {

/// Controls of the cloth-vs-collider response (Bridson, Fedkiw, Anderson 2002, adapted to one
/// linearized implicit step per substep as in the paper, sec. 3.2).
///
/// penalty_stiffness: a vertex resting under its own weight sinks g h^2 / penalty_stiffness into the
/// contact distance (17 um at 10 and h = 1/240 s); draped cloth concentrates the weight of its
/// hanging parts on a few contacts, so it must be well above 1 (docs/benchmarks.md).
/// stick_damping: a vertex held by static friction creeps at (tangential acceleration) * h /
/// stick_damping.  The traversal settings change only the time, never the result (paper sec. 5; threads are the simulator's).
#define MUSLIN_COLLISION_SETTINGS_FIELDS(X)                                                                    \
    X(double, penalty_stiffness, 10.0, "penalty spring per proximity contact, in units of m / h^2")            \
    X(double, stick_damping, 1000.0, "cap of the tangential friction damping while sticking, in units of m / h") \
    X(double, ccd_thickness_fraction, 0.1,                                                                     \
      "CCD thickness as a fraction of each collider's contact distance (impacts: crossings within it)")        \
    X(int, impulse_iterations, 4, "passes of stopping impulses, each re-running CCD, before the fail-safe")    \
    X(bool, ccd_from_proximity, true,                                                                          \
      "CCD tests only the step's proximity pairs when the motion cannot reach others (same impacts, less time)") \
    X(TraversalSettings, traversal, TraversalSettings(), "split strategy, seed and work threshold of the BVH traversals")

struct CollisionSettings {
    MUSLIN_FIELDS(CollisionSettings, MUSLIN_COLLISION_SETTINGS_FIELDS)

    /// Throws std::invalid_argument naming the setting and a sensible range.
    void validate() const;
};

}  // namespace muslin
