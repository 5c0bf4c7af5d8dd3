#pragma once
#include "muslin/common/types.hpp"

namespace muslin {

/// Conservative filters run before the exact CCD tests (ccd.hpp), after the deforming
/// non-penetration filters of Tang, Manocha, Tong 2010 (sec. 4): a pair they reject cannot be
/// reported by the exact test, so skipping it never changes a result.  Two tests, cheapest first:
///   1. the boxes swept by the two primitives over the step, one grown by thickness_m, are
///      disjoint: the primitives stay farther apart than thickness_m (the traversal's volumes bound
///      whole triangles, so most vertex-triangle and edge-edge pairs of an overlapping triangle
///      pair fail this);
///   2. the coplanarity cubic f(t) = (e1(t) x e2(t)) . w(t), written in the Bernstein basis over
///      [0, 1], has all four coefficients of one sign and beyond the exact test's grazing
///      tolerance: f(t), a convex combination of them, then keeps that sign on the whole step, so
///      the four points are never coplanar, and the exact test only reports contacts at coplanar
///      instants (or, when f vanishes identically, by advancement, which this test leaves alone).
/// Points as in vertex_triangle_ccd / edge_edge_ccd: the step's start (_0) and end (_1).
bool vertex_triangle_may_collide(const Vec3& p_0, const Vec3& a_0, const Vec3& b_0, const Vec3& c_0, const Vec3& p_1,
                                 const Vec3& a_1, const Vec3& b_1, const Vec3& c_1, double thickness_m);

bool edge_edge_may_collide(const Vec3& p0_0, const Vec3& p1_0, const Vec3& q0_0, const Vec3& q1_0, const Vec3& p0_1,
                           const Vec3& p1_1, const Vec3& q0_1, const Vec3& q1_1, double thickness_m);

}  // namespace muslin
