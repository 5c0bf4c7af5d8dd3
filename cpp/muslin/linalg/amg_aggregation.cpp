#include "muslin/linalg/amg_aggregation.hpp"

#include <cmath>

namespace muslin {

AmgAggregation aggregate_nodes(const AmgNodeGraph& g, const std::vector<char>& active, double theta) {
    const Index n = g.num_nodes();
    const Index num_parts = static_cast<Index>(g.part_begin.size()) - 1;
    std::vector<Index> part_of(n, 0);
    for (Index p = 0; p < num_parts; ++p)
        for (Index i = g.part_begin[p]; i < g.part_begin[p + 1]; ++i) part_of[i] = p;
    auto same_part_active = [&](Index i, Index j) { return j != i && active[j] && part_of[j] == part_of[i]; };
    auto relative = [&](Index i, Index k) {
        const double d = std::sqrt(g.diagonal_norm[i] * g.diagonal_norm[g.adjacent[k]]);
        return d > 0.0 ? g.coupling_norm[k] / d : 0.0;
    };
    auto strong = [&](Index i, Index k) { return same_part_active(i, g.adjacent[k]) && relative(i, k) >= theta; };

    AmgAggregation out;
    out.aggregate_of_node.assign(n, -1);
    out.part_begin.assign(1, 0);
    auto& agg = out.aggregate_of_node;
    Index count = 0;
    for (Index p = 0; p < num_parts; ++p) {
        const Index b = g.part_begin[p], e = g.part_begin[p + 1];
        const Index first_of_part = count;
        // Phase 1: root aggregates.
        for (Index i = b; i < e; ++i) {
            if (!active[i] || agg[i] >= 0) continue;
            bool has_strong = false, free_neighbourhood = true;
            for (Index k = g.begin[i]; k < g.begin[i + 1]; ++k)
                if (strong(i, k)) {
                    has_strong = true;
                    if (agg[g.adjacent[k]] >= 0) free_neighbourhood = false;
                }
            if (!has_strong || !free_neighbourhood) continue;
            agg[i] = count;
            for (Index k = g.begin[i]; k < g.begin[i + 1]; ++k)
                if (strong(i, k)) agg[g.adjacent[k]] = count;
            ++count;
        }
        // Phase 2: join the strongest aggregated strong neighbour (aggregates of phase 1 only).
        std::vector<Index> joined;
        for (Index i = b; i < e; ++i) {
            if (!active[i] || agg[i] >= 0) continue;
            Index best = -1;
            double best_strength = -1.0;
            for (Index k = g.begin[i]; k < g.begin[i + 1]; ++k) {
                const Index j = g.adjacent[k];
                if (strong(i, k) && agg[j] >= first_of_part && relative(i, k) > best_strength) {
                    best = agg[j];
                    best_strength = relative(i, k);
                }
            }
            if (best >= 0) joined.push_back(i), joined.push_back(best);
        }
        for (size_t k = 0; k < joined.size(); k += 2) agg[joined[k]] = joined[k + 1];
        // Phase 3: isolated nodes join their strongest same-part neighbour's aggregate, else stand alone.
        for (Index i = b; i < e; ++i) {
            if (!active[i] || agg[i] >= 0) continue;
            Index best = -1;
            double best_strength = -1.0;
            for (Index k = g.begin[i]; k < g.begin[i + 1]; ++k) {
                const Index j = g.adjacent[k];
                if (same_part_active(i, j) && agg[j] >= 0 && relative(i, k) > best_strength) {
                    best = agg[j];
                    best_strength = relative(i, k);
                }
            }
            agg[i] = best >= 0 ? best : count++;
        }
        out.part_begin.push_back(count);
    }
    return out;
}

}  // namespace muslin
