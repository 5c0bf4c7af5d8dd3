#include "muslin/collision/broad_phase/work_estimate.hpp"

#include <algorithm>

namespace muslin {

std::int64_t WorkEstimate::lookup(Index a, Index b) const {
    const std::uint64_t k = key(a, b);
    auto it = std::lower_bound(m_entries.begin(), m_entries.end(), k,
                               [](const std::pair<std::uint64_t, std::int64_t>& e, std::uint64_t v) { return e.first < v; });
    return (it != m_entries.end() && it->first == k) ? it->second : 0;
}

void WorkEstimate::replace(std::vector<std::pair<std::uint64_t, std::int64_t>> entries, std::int64_t total) {
    std::sort(entries.begin(), entries.end());
    m_entries = std::move(entries);
    m_total = total;
}

}  // namespace muslin
