#pragma once
#include <array>

#include "muslin/common/types.hpp"

namespace muslin {

/// The vertex-sharing tests every collision stage culls by (adjacent primitives always touch, so
/// testing them would report the mesh's own connectivity as contacts).

/// True if triangle f of `triangles` has vertex v as a corner.
inline bool triangle_has_vertex(const MatX3i& triangles, Index f, Index v) {
    return triangles(f, 0) == v || triangles(f, 1) == v || triangles(f, 2) == v;
}

/// True if corner triples a and b have a vertex in common.  All nine comparisons, or-ed without
/// branches: asked for most leaf pairs of a self pass, where an early exit mispredicts.
inline bool corners_share_vertex(const std::array<Index, 3>& a, const std::array<Index, 3>& b) {
    return ((a[0] == b[0]) | (a[0] == b[1]) | (a[0] == b[2]) | (a[1] == b[0]) | (a[1] == b[1]) | (a[1] == b[2]) |
            (a[2] == b[0]) | (a[2] == b[1]) | (a[2] == b[2])) != 0;
}

/// True if triangles f and g of `triangles` have a corner in common.
inline bool triangles_share_vertex(const MatX3i& triangles, Index f, Index g) {
    return corners_share_vertex({triangles(f, 0), triangles(f, 1), triangles(f, 2)},
                                {triangles(g, 0), triangles(g, 1), triangles(g, 2)});
}

/// True if edges a and b (vertex pairs) have an end in common.
inline bool edges_share_vertex(const std::array<Index, 2>& a, const std::array<Index, 2>& b) {
    return ((a[0] == b[0]) | (a[0] == b[1]) | (a[1] == b[0]) | (a[1] == b[1])) != 0;
}

}  // namespace muslin
