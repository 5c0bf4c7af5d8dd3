#pragma once
#include <vector>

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

/// Weights of one point's closest-feature contacts sorted closest first: the first counts fully,
/// each later one by how distinct its normal is from every earlier one that counts.  Two contacts
/// whose normals are within ~14 degrees (cos 0.97) are one contact seen twice (two faces' closest
/// points at the same spot of one surface: a shared edge or corner, which is_closest_feature keeps
/// through each of its triangles), and only the closer counts; normals ~30 degrees apart (cos 0.87:
/// two sheets of a fold, or two surfaces) both count; in between the farther fades in linearly, so
/// that no contact switches on with a finite force as the point moves (that switching made cloth
/// buzz).
void weigh_by_distinct_normals(const std::vector<Vec3>& normals, std::vector<double>& weights);

}  // namespace muslin
