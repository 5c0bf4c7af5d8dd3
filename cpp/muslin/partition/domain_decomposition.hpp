#pragma once
#include <array>
#include <vector>

#include "muslin/common/types.hpp"

namespace muslin {

/// Non-overlapping vertex decomposition of the scene's vertex graph into `num_parts` domains
/// (METIS k-way; paper sec. 4.1) and the solver's vertex order (sec. 4.2): each part contiguous,
/// its interior vertices (no neighbour in another part) before its interface vertices, and a
/// reverse Cuthill-McKee order inside each group for locality.  Built once per topology.
class DomainDecomposition final {
public:
    /// `edges`: the coupled vertex pairs (any order, duplicates allowed).  num_parts is clamped
    /// to [1, num_vertices].  The METIS seed is fixed, so the result is reproducible.
    DomainDecomposition(Index num_vertices, const std::vector<std::array<Index, 2>>& edges, Index num_parts);

    Index num_vertices() const { return static_cast<Index>(m_old_of_new.size()); }
    Index num_parts() const { return static_cast<Index>(m_part_begin.size()) - 1; }
    /// Solver index -> user (model) index, and back.
    const std::vector<Index>& old_of_new() const { return m_old_of_new; }
    const std::vector<Index>& new_of_old() const { return m_new_of_old; }
    /// Part p owns solver indices [part_begin(p), part_end(p)); the first num_interior(p) of them are interior.
    Index part_begin(Index p) const { return m_part_begin[p]; }
    Index part_end(Index p) const { return m_part_begin[p + 1]; }
    Index num_interior(Index p) const { return m_num_interior[p]; }
    /// Part of each solver index.
    const std::vector<Index>& part_of_new() const { return m_part_of_new; }
    /// Number of edges whose ends lie in different parts (METIS objective).
    Index edge_cut() const { return m_edge_cut; }

private:
    std::vector<Index> m_old_of_new, m_new_of_old, m_part_begin, m_num_interior, m_part_of_new;
    Index m_edge_cut = 0;
};

}  // namespace muslin
