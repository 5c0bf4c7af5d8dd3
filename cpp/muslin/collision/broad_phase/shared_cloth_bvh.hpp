#pragma once
#include "muslin/collision/broad_phase/bvh.hpp"
#include "muslin/collision/broad_phase/curvature_cull.hpp"
#include "muslin/common/parallel.hpp"
#include "muslin/common/types.hpp"

namespace muslin {

/// The one hierarchy over all cloths' triangles that every cloth pass of a step shares (issue 13):
/// the collider pass and the cloth-cloth pass, proximity at x0 (static volumes, inflated by
/// `proximity_margin_m`) and CCD over x0 -> x1 (swept volumes, inflated by `ccd_margin_m`).  The
/// margins are the largest any pass needs (the cloth-cloth ones: half its thickness on each side);
/// a pass that needs less, the collider pass, gets a few more candidate pairs but never another
/// contact, since the exact leaf tests decide.  A refit for positions the tree already bounds is
/// skipped, so the collider pass reuses what the cloth-cloth pass refitted.  The nodes' normal
/// cones (curvature_cull.hpp) are refitted with the volumes, for the cloth-cloth pass's culling.
/// Holds references into itself: not copyable or movable.
class SharedClothBvh final {
public:
    SharedClothBvh(ConstRefX3 rest, const MatX3i& triangles, double proximity_margin_m, double ccd_margin_m);
    SharedClothBvh(const SharedClothBvh&) = delete;
    SharedClothBvh& operator=(const SharedClothBvh&) = delete;

    const Bvh& bvh() const { return m_bvh; }
    /// Normal cones and contours of the tree's nodes, for the positions the volumes bound.
    const CurvatureCull& curvature() const { return m_curvature; }
    /// Static volumes at x (proximity); false if the tree already held exactly them.
    bool refit_static(ConstRefX3 x, const Parallelism& par);
    /// Swept volumes over x0 -> x1 (CCD); false if the tree already held exactly them.
    bool refit_swept(ConstRefX3 x0, ConstRefX3 x1, const Parallelism& par);
    double proximity_margin() const { return m_proximity_margin; }
    double ccd_margin() const { return m_ccd_margin; }
    /// Refits done so far (tests and stats).
    long refits() const { return m_refits; }

private:
    bool refit(ConstRefX3 x0, ConstRefX3 x1, double margin_m, const Parallelism& par);

    Bvh m_bvh;
    CurvatureCull m_curvature;
    double m_proximity_margin, m_ccd_margin;
    MatX3 m_x0, m_x1;  ///< what the volumes bound now (x1 == x0 for static volumes)
    double m_margin = -1.0;
    long m_refits = 0;
};

}  // namespace muslin
