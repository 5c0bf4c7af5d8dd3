#include "muslin/collision/broad_phase/shared_cloth_bvh.hpp"

#include <stdexcept>

namespace muslin {

SharedClothBvh::SharedClothBvh(ConstRefX3 rest, const MatX3i& triangles, double proximity_margin_m, double ccd_margin_m)
    : m_bvh(rest, triangles),
      m_curvature(m_bvh, MeshPrimitives(triangles), rest),
      m_proximity_margin(proximity_margin_m), m_ccd_margin(ccd_margin_m) {
    if (!(proximity_margin_m >= 0.0 && ccd_margin_m >= 0.0))
        throw std::invalid_argument("SharedClothBvh: margins must be >= 0 metres.");
}

bool SharedClothBvh::refit_static(ConstRefX3 x, const Parallelism& par) { return refit(x, x, m_proximity_margin, par); }

bool SharedClothBvh::refit_swept(ConstRefX3 x0, ConstRefX3 x1, const Parallelism& par) {
    return refit(x0, x1, m_ccd_margin, par);
}

bool SharedClothBvh::refit(ConstRefX3 x0, ConstRefX3 x1, double margin_m, const Parallelism& par) {
    // Comparing positions reads 2 x 24 bytes per vertex; a refit reads them and writes a 72-byte
    // volume per node, two nodes per triangle.
    if (margin_m == m_margin && m_x0.rows() == x0.rows() && m_x0 == x0 && m_x1 == x1) return false;
    m_bvh.refit(x0, x1, margin_m, par);
    m_curvature.refit(x0, x1, par);
    m_x0 = x0;
    m_x1 = x1;
    m_margin = margin_m;
    ++m_refits;
    return true;
}

}  // namespace muslin
