#pragma once
#include <cstdint>
#include <utility>
#include <vector>

#include "muslin/common/types.hpp"

namespace muslin {

/// Work per node pair of the collision tree from the previous traversal (paper sec. 5.2): the
/// number of tests in the pair's subtree, counted and back-propagated during the traversal itself
/// (the last child to finish adds its parent's total to the grandparent).  Only node pairs that can
/// hold work_threshold tests are kept: a pair below that has all its descendants below it too, so
/// no task decision ever needs them.  One WorkEstimate per traversed pair of hierarchies.
class WorkEstimate final {
public:
    /// Previous-pass work of node pair (a, b), 0 if it was not tracked or not reached.
    std::int64_t lookup(Index a, Index b) const;
    std::int64_t total() const { return m_total; }
    Index size() const { return static_cast<Index>(m_entries.size()); }
    bool empty() const { return m_entries.empty() && m_total == 0; }
    void clear() {
        m_entries.clear();
        m_slots.clear();
        m_total = 0;
    }
    /// Installs a pass's counts (key(a, b), work), any order; keeps them sorted by key, so that their
    /// order, and the hash table's, does not depend on which thread recorded what.
    void replace(std::vector<std::pair<std::uint64_t, std::int64_t>> entries, std::int64_t total);
    static std::uint64_t key(Index a, Index b) {
        return pack_pair(a, b);
    }

private:
    std::vector<std::pair<std::uint64_t, std::int64_t>> m_entries;
    /// Open addressing over m_entries (index + 1 per slot, 0 empty; a power of two at most half
    /// full): a traversal looks up every tracked pair's children, and a binary search over
    /// thousands of entries was 2.6% of a dress step.
    std::vector<std::uint32_t> m_slots;
    std::int64_t m_total = 0;
};

}  // namespace muslin
