#pragma once
#include <cstdint>

#include "muslin/collision/narrow_phase/detector.hpp"
#include "muslin/common/fields.hpp"

namespace muslin {

/// Cost and outcome of one step's collision handling, with the paper's names (sec. 6.2:
/// coll_handling = coll_refit + coll_traversal + coll_response).  Traversal work covers every
/// pass; estimated_work / estimated_actual_work only the full traversals that had a previous
/// pass's estimate, whose relative difference is the paper's Fig. 2 work-estimate error.
#define MUSLIN_COLLISION_STATS_FIELDS(X)                                                                       \
    X(double, coll_refit, 0.0, sum, "seconds refitting the hierarchies")                                       \
    X(double, coll_traversal, 0.0, sum, "seconds in traversals, leaf tests and contact sorting")               \
    X(double, coll_response, 0.0, sum, "seconds turning contacts into terms, impulses and fail-safe moves")    \
    X(int, contacts, 0, sum, "proximity contacts taken into the implicit step")                                \
    X(int, ccd_impacts, 0, sum, "collider CCD impacts after the solve (first pass)")                           \
    X(int, impulse_passes, 0, sum, "collider CCD passes that found impacts and applied impulses")              \
    X(int, ccd_from_proximity, 0, sum, "collider CCD passes that tested only the step's proximity pairs (the motion too small to reach others)") \
    X(int, failsafe_projected, 0, sum, "vertices the fail-safe projected out of a collider face")              \
    X(int, failsafe_frozen, 0, sum, "vertices the fail-safe held at their start position")                     \
    X(int, self_contacts, 0, sum, "cloth-cloth proximity pairs within the contact distance")                 \
    X(int, self_impacts, 0, sum, "cloth-cloth CCD impacts after the solve (first pass)")                       \
    X(int, impact_zones, 0, sum, "rigid impact zones of the cloth-cloth fail-safe (last zone pass)")           \
    X(int, self_frozen, 0, sum, "vertices the cloth-cloth fail-safe held at x0")                               \
    X(int, cloth_refits, 0, sum, "refits of the one cloth hierarchy all passes share (static at x0, swept per CCD pass)") \
    X(std::int64_t, bv_tests, 0, sum, "k-DOP overlap tests of all passes")                                     \
    X(std::int64_t, culled_regions, 0, sum, "cloth-cloth node pairs skipped whole by the curvature culling") \
    X(std::int64_t, leaf_tests, 0, sum, "candidate triangle pairs the traversals of all passes handed to the leaf tests") \
    X(std::int64_t, exact_tests, 0, sum, "exact vertex-triangle and edge-edge tests (proximity or CCD) of all passes") \
    X(std::int64_t, filtered_pairs, 0, sum, "pairs dropped by the filters: before an exact test or, as duplicates, after it") \
    X(std::int64_t, separated_pairs, 0, sum, "proximity leaf pairs culled whole before their feature tests: one triangle lies beyond the other's plane by more than the contact distance") \
    X(std::int64_t, neighbour_pairs, 0, sum, "cloth-cloth leaf pairs whose rest-neighbour feature pairs proximity left out untested") \
    X(std::int64_t, impacts, 0, sum, "CCD impacts found by all passes, collider and cloth-cloth")                \
    X(std::int64_t, traversal_tasks, 0, sum, "OpenMP tasks of all traversals")                                 \
    X(std::int64_t, impulse_colors, 0, sum, "colors of the impulse sweeps: sets of contacts sharing no free vertex, applied in parallel") \
    X(std::int64_t, parallel_sweeps, 0, sum, "impulse sweeps run by a team of two or more threads (depends on threads)") \
    X(std::int64_t, estimated_work, 0, sum, "previous-pass work estimate of the estimated traversals")         \
    X(std::int64_t, estimated_actual_work, 0, sum, "actual work of those traversals")

struct CollisionStats {
    MUSLIN_STATS(CollisionStats, MUSLIN_COLLISION_STATS_FIELDS)

    double total() const { return coll_refit + coll_traversal + coll_response; }
    /// Adds one detection pass's time and work.
    void add(const DetectionStats& d) {
        coll_traversal += d.traversal.seconds + d.sort_seconds;
        bv_tests += d.traversal.bv_tests;
        leaf_tests += d.traversal.leaf_tests;
        culled_regions += d.traversal.culled_regions;
        exact_tests += d.vertex_triangle_tests + d.edge_edge_tests - d.filtered_tests;
        filtered_pairs += d.filtered_tests;
        neighbour_pairs += d.skipped_pairs;
        separated_pairs += d.separated_pairs;
        traversal_tasks += d.traversal.tasks;
        if (d.traversal.estimated_work > 0) {
            estimated_work += d.traversal.estimated_work;
            estimated_actual_work += d.traversal.actual_work;
        }
    }
};

}  // namespace muslin
