#include "muslin/partition/domain_decomposition.hpp"

#include <metis.h>

#include <algorithm>
#include <deque>
#include <numeric>
#include <stdexcept>
#include <string>

namespace muslin {

namespace {

struct Graph {
    std::vector<idx_t> xadj, adjncy;
};

Graph make_graph(Index n, const std::vector<std::array<Index, 2>>& edges) {
    std::vector<std::vector<Index>> adjacency(n);
    for (const auto& e : edges) {
        if (e[0] < 0 || e[0] >= n || e[1] < 0 || e[1] >= n)
            throw std::invalid_argument("DomainDecomposition: pair (" + std::to_string(e[0]) + ", " + std::to_string(e[1]) +
                                        ") names a vertex outside [0, " + std::to_string(n) + ")");
        if (e[0] == e[1]) continue;
        adjacency[e[0]].push_back(e[1]);
        adjacency[e[1]].push_back(e[0]);
    }
    Graph g;
    g.xadj.assign(n + 1, 0);
    for (Index v = 0; v < n; ++v) {
        auto& a = adjacency[v];
        std::sort(a.begin(), a.end());
        a.erase(std::unique(a.begin(), a.end()), a.end());
        g.xadj[v + 1] = g.xadj[v] + static_cast<idx_t>(a.size());
        g.adjncy.insert(g.adjncy.end(), a.begin(), a.end());
    }
    return g;
}

/// Reverse Cuthill-McKee order of `vertices` (a subset), using only edges inside the subset.
/// Each connected piece starts from a minimum-degree vertex; neighbours by increasing degree.
std::vector<Index> reverse_cuthill_mckee(const Graph& g, const std::vector<Index>& vertices, std::vector<char>& in_set,
                                         std::vector<char>& visited) {
    for (Index v : vertices) in_set[v] = 1;
    auto degree = [&](Index v) {
        idx_t d = 0;
        for (idx_t k = g.xadj[v]; k < g.xadj[v + 1]; ++k) d += in_set[g.adjncy[k]];
        return d;
    };
    std::vector<Index> by_degree(vertices);
    std::stable_sort(by_degree.begin(), by_degree.end(), [&](Index a, Index b) { return degree(a) < degree(b); });
    std::vector<Index> order;
    order.reserve(vertices.size());
    std::vector<Index> neighbours;
    for (Index seed : by_degree) {
        if (visited[seed]) continue;
        std::deque<Index> queue{seed};
        visited[seed] = 1;
        while (!queue.empty()) {
            const Index v = queue.front();
            queue.pop_front();
            order.push_back(v);
            neighbours.clear();
            for (idx_t k = g.xadj[v]; k < g.xadj[v + 1]; ++k) {
                const Index w = g.adjncy[k];
                if (in_set[w] && !visited[w]) {
                    visited[w] = 1;
                    neighbours.push_back(w);
                }
            }
            std::stable_sort(neighbours.begin(), neighbours.end(), [&](Index a, Index b) { return degree(a) < degree(b); });
            queue.insert(queue.end(), neighbours.begin(), neighbours.end());
        }
    }
    for (Index v : vertices) in_set[v] = 0;
    std::reverse(order.begin(), order.end());
    return order;
}

}  // namespace

DomainDecomposition::DomainDecomposition(Index n, const std::vector<std::array<Index, 2>>& edges, Index num_parts) {
    if (n <= 0) throw std::invalid_argument("DomainDecomposition: empty graph");
    num_parts = std::max<Index>(1, std::min(num_parts, n));
    const Graph g = make_graph(n, edges);

    std::vector<idx_t> part(n, 0);
    if (num_parts > 1) {  // METIS_PartGraphKway with nparts == 1 dies with SIGFPE (5.1 and 5.2)
        idx_t nvtxs = n, ncon = 1, nparts = num_parts, objval = 0;
        idx_t options[METIS_NOPTIONS];
        METIS_SetDefaultOptions(options);
        options[METIS_OPTION_SEED] = 7;
        options[METIS_OPTION_NUMBERING] = 0;
        options[METIS_OPTION_CONTIG] = 0;
        std::vector<idx_t> xadj = g.xadj, adjncy = g.adjncy;
        const int status = METIS_PartGraphKway(&nvtxs, &ncon, xadj.data(), adjncy.empty() ? nullptr : adjncy.data(),
                                               nullptr, nullptr, nullptr, &nparts, nullptr, nullptr, options, &objval,
                                               part.data());
        if (status != METIS_OK)
            throw std::runtime_error("METIS_PartGraphKway failed with status " + std::to_string(status));
    }

    // Group vertices by part; inside a part, interior then interface, each in RCM order.
    std::vector<std::vector<Index>> interior(num_parts), interface(num_parts);
    for (Index v = 0; v < n; ++v) {
        bool is_interface = false;
        for (idx_t k = g.xadj[v]; k < g.xadj[v + 1]; ++k) is_interface |= part[g.adjncy[k]] != part[v];
        (is_interface ? interface : interior)[part[v]].push_back(v);
    }
    for (Index v = 0; v < n; ++v)
        for (idx_t k = g.xadj[v]; k < g.xadj[v + 1]; ++k) m_edge_cut += (part[g.adjncy[k]] != part[v] && g.adjncy[k] > v);

    std::vector<char> in_set(n, 0), visited(n, 0);
    m_part_begin.assign(1, 0);
    for (Index p = 0; p < num_parts; ++p) {
        for (const auto* group : {&interior[p], &interface[p]}) {
            const std::vector<Index> order = reverse_cuthill_mckee(g, *group, in_set, visited);
            m_old_of_new.insert(m_old_of_new.end(), order.begin(), order.end());
        }
        m_num_interior.push_back(static_cast<Index>(interior[p].size()));
        m_part_begin.push_back(static_cast<Index>(m_old_of_new.size()));
    }
    m_new_of_old.assign(n, -1);
    for (Index i = 0; i < n; ++i) m_new_of_old[m_old_of_new[i]] = i;
    m_part_of_new.resize(n);
    for (Index p = 0; p < num_parts; ++p)
        std::fill(m_part_of_new.begin() + m_part_begin[p], m_part_of_new.begin() + m_part_begin[p + 1], p);
}

}  // namespace muslin
