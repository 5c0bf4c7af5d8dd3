#pragma once
#include <vector>

#include "muslin/common/types.hpp"

namespace muslin {

/// Node graph of one multigrid level: node i's neighbours [begin[i], begin[i+1]) in `adjacent`, each
/// with the Frobenius norm of the coupling block ||A_ij||_F (symmetric: j lists i with the same
/// norm).  `diagonal_norm[i]` = ||A_ii||_F.  Nodes are numbered part by part (solver order):
/// part p owns [part_begin[p], part_begin[p + 1]).
struct AmgNodeGraph {
    std::vector<Index> begin, adjacent, part_begin;
    std::vector<double> coupling_norm, diagonal_norm;
    Index num_nodes() const { return static_cast<Index>(diagonal_norm.size()); }
};

/// Aggregates of one level: aggregate_of_node[i] (-1 for an excluded, i.e. constrained, node);
/// aggregates are numbered part by part, part p owning [part_begin[p], part_begin[p + 1]).
struct AmgAggregation {
    std::vector<Index> aggregate_of_node, part_begin;
    Index num_aggregates() const { return part_begin.empty() ? 0 : part_begin.back(); }
};

/// Standard (Vanek-Mandel-Brezina) aggregation, run part by part so that no aggregate crosses a part.
/// j is a strong neighbour of i when ||A_ij||_F >= theta * sqrt(||A_ii||_F ||A_jj||_F) (a symmetric
/// test) and i, j are both active and in the same part.
///   1. in node order, an unaggregated node whose strong neighbours are all unaggregated forms an
///      aggregate with them;
///   2. a node left over joins the aggregate of its strongest strong neighbour;
///   3. a node with no strong neighbour (isolated) joins the aggregate of its strongest same-part
///      neighbour, and forms a singleton only when it has none: every active node ends in exactly
///      one aggregate.
/// Deterministic (no randomness, ties to the lower index).
AmgAggregation aggregate_nodes(const AmgNodeGraph& graph, const std::vector<char>& active, double theta);

}  // namespace muslin
