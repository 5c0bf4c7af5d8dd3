#pragma once
#include "muslin/collision/narrow_phase/mesh_primitives.hpp"
#include "muslin/common/types.hpp"

namespace muslin {

/// Whether the closest point of triangle f to p (`weights`, its barycentric weights from
/// point_triangle_proximity, at `distance`) is a closest point of the surface around it: a face's
/// interior always is; a point on an edge or at a corner only when no other triangle holding that
/// edge or corner comes closer to p.  The contacts that pass are the local minima of the distance
/// from p to the surface, one per surface sheet: over a flat or convex tessellation exactly one,
/// wherever p lies, with a distance and a normal that are continuous across collider vertices and
/// edges (the triangles next to the closest one also come within reach, through their boundary,
/// and would otherwise add contacts that appear and vanish as p moves).  x: #V x 3 positions.
bool is_closest_feature(const MeshPrimitives& primitives, ConstRefX3 x, Index f, const Vec3& weights, const Vec3& p,
                        double distance);

}  // namespace muslin
