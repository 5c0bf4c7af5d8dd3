#include "muslin/collision/broad_phase/traversal.hpp"
#include "muslin/common/parallel.hpp"
#include "muslin/mesh/adjacency.hpp"

#include <stdexcept>

#include <omp.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <deque>

namespace muslin {

namespace {

// A node pair of the collision tree that can hold work_threshold tests.  It collects the work of its
// subtree: its own test plus each child's total.  `pending` counts unfinished children plus one
// for the expanding task; whoever brings it to zero completes the frame and hands the total up.
// That is the whole back-propagation: no pass over the collision tree after the traversal.
struct Frame {
    Index a = -1, b = -1;
    Frame* parent = nullptr;
    std::atomic<std::int64_t> work{0};
    std::atomic<int> pending{0};
};

// `ask`: whether the region cull's pair test may still skip this pair (a self pair of distinct
// nodes whose ancestors were not found to share too few vertices).
struct Entry {
    Index a, b;
    Frame* parent;
    bool ask;
};

struct NodePair {
    Index a, b;
    bool ask;
};

// Per-thread accumulators, padded so threads do not share cache lines.
struct alignas(64) ThreadState {
    std::int64_t bv_tests = 0, leaf_tests = 0, culled = 0, culled_regions = 0, cull_work = 0, tasks = 0;
    double abs_error = 0.0, tracked_actual = 0.0;
    std::vector<std::pair<std::uint64_t, std::int64_t>> records;
    std::deque<Frame> frames;                    // stable addresses: tasks on other threads point here
    std::vector<NodePair> scratch;               // stack of the inline kernel (it never yields)
};

inline std::uint64_t splitmix64(std::uint64_t z) {
    z += 0x9E3779B97F4A7C15ull;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

template <int K>
class Traversal {
public:
    Traversal(const KDopBvh<K>& a, const KDopBvh<K>& b, bool self, const TraversalSettings& settings,
              const WorkEstimate& previous, const LeafVisitor& visit, int slots, const RegionCull* cull)
        : m_a(a), m_b(b), m_self(self), m_settings(settings), m_previous(previous), m_visit(visit), m_cull(cull),
          m_threads(slots),
          m_ask_pairs(cull && cull->pair),
          m_threshold(std::max<std::int64_t>(3, settings.work_threshold)),
          // Without a previous pass there is nothing to estimate from: split like leftmost once.
          m_use_estimate(settings.strategy == SplitStrategy::work_estimate && !previous.empty()) {}

    std::int64_t run() {
        Frame root;  // sentinel: collects the total, never recorded
        root.pending.store(1);
        // Never more threads than processors (spinning tasks on a shared core stall everyone), and
        // one thread when the previous pass was too small to be worth a team.
        int threads = static_cast<int>(m_threads.size());
        if (!m_previous.empty() && m_previous.total() < 4 * m_threshold) threads = 1;
        threads = team_size(threads);  // also 1 in a forked child, where libgomp cannot start a team
        m_parallel = threads > 1;
        if (!m_parallel) {
            // No region at all: even a one-thread region enters libgomp, which hangs in a forked child.
            run_task(Entry{0, 0, &root, false});
            return root.work.load();
        }
#pragma omp parallel num_threads(threads)
#pragma omp single
        run_task(Entry{0, 0, &root, false});
        return root.work.load();
    }

    std::vector<ThreadState>& threads() { return m_threads; }

private:
    struct Children {
        std::array<std::array<Index, 2>, 4> pair;
        int count = 0;
        bool ask = false;  // Entry::ask of every child pair
    };

    // Upper bound on the tests below a node pair: every pair of their nodes once, plus every pair of
    // their leaves.  Monotone towards the leaves, so a pair below the threshold has no descendant
    // above it.
    bool tracked(Index a, Index b) const {
        const std::int64_t na = m_a.node(a).num_leaves, nb = m_b.node(b).num_leaves;
        return (2 * na - 1) * (2 * nb - 1) + na * nb >= m_threshold;
    }

    // The one node kernel, used by inline and tracked traversal alike: tests node pair (a, b),
    // returns its own work and fills the children to descend into.
    std::int64_t visit_pair(Index a, Index b, bool ask, ThreadState& ts, int slot, Children& ch) const {
        ch.count = 0;
        const auto& na = m_a.node(a);
        const auto& nb = m_b.node(b);
        if (m_self && a == b) {  // a subtree against itself: no test, three child pairs
            if (na.is_leaf()) return 0;
            std::int64_t cull_work = 0;
            if (m_cull && m_cull->node) {
                const bool flat = m_cull->node(a, cull_work);
                ts.cull_work += cull_work;
                if (flat) {
                    ++ts.culled_regions;
                    return cull_work;
                }
            }
            ch.pair[0] = {na.left, na.left};
            ch.pair[1] = {na.right, na.right};
            ch.pair[2] = {na.left, na.right};
            ch.count = 3;
            ch.ask = m_ask_pairs;
            return cull_work;
        }
        ++ts.bv_tests;
        if (!m_a.volume(a).overlaps(m_b.volume(b))) return 1;
        ch.ask = ask;
        std::int64_t own = 1;
        if (ask && !na.is_leaf() && !nb.is_leaf()) {
            std::int64_t cull_work = 0;
            const PairCull verdict = m_cull->pair(a, b, cull_work);
            ts.cull_work += cull_work;
            own += cull_work;
            if (verdict == PairCull::skip) {
                ++ts.culled_regions;
                return own;
            }
            ch.ask = verdict == PairCull::test;
        }
        if (na.is_leaf() && nb.is_leaf()) {
            Index f = na.triangle, g = nb.triangle;
            if (m_self) {
                if (triangles_share_vertex(m_a.triangles(), f, g)) {
                    ++ts.culled;
                    return 1;
                }
                if (f > g) std::swap(f, g);
            }
            ++ts.leaf_tests;
            m_visit(slot, f, g);
            return 2;
        }
        if (nb.is_leaf()) {
            ch.pair[0] = {na.left, b};
            ch.pair[1] = {na.right, b};
            ch.count = 2;
        } else if (na.is_leaf()) {
            ch.pair[0] = {a, nb.left};
            ch.pair[1] = {a, nb.right};
            ch.count = 2;
        } else {
            ch.pair[0] = {na.left, nb.left};
            ch.pair[1] = {na.left, nb.right};
            ch.pair[2] = {na.right, nb.left};
            ch.pair[3] = {na.right, nb.right};
            ch.count = 4;
        }
        return own;
    }

    // Depth-first over an untracked subtree on an explicit stack; never creates tasks.
    std::int64_t inline_subtree(Index a, Index b, bool ask, ThreadState& ts, int slot) const {
        auto& stack = ts.scratch;
        const size_t base = stack.size();
        stack.push_back({a, b, ask});
        std::int64_t work = 0;
        Children ch;
        while (stack.size() > base) {
            const NodePair p = stack.back();
            stack.pop_back();
            work += visit_pair(p.a, p.b, p.ask, ts, slot, ch);
            for (int i = ch.count - 1; i >= 0; --i) stack.push_back({ch.pair[i][0], ch.pair[i][1], ch.ask});
        }
        return work;
    }

    void complete(Frame* f, std::int64_t work, ThreadState& ts) const {
        while (f) {
            f->work.fetch_add(work, std::memory_order_relaxed);
            if (f->pending.fetch_sub(1, std::memory_order_acq_rel) != 1) return;
            work = f->work.load(std::memory_order_relaxed);
            if (f->a >= 0) {
                ts.records.emplace_back(WorkEstimate::key(f->a, f->b), work);
                if (!m_previous.empty()) {
                    ts.abs_error += std::abs(static_cast<double>(m_previous.lookup(f->a, f->b) - work));
                    ts.tracked_actual += static_cast<double>(work);
                }
            }
            f = f->parent;
        }
    }

    int pick_immediate(const Children& ch, Index a, Index b, const std::array<std::int64_t, 4>& est) const {
        if (m_settings.strategy == SplitStrategy::randomized)
            return static_cast<int>(splitmix64(m_settings.seed ^ WorkEstimate::key(a, b)) % ch.count);
        if (!m_use_estimate) return 0;
        int best = 0;
        for (int i = 1; i < ch.count; ++i)
            if (est[i] > est[best]) best = i;
        return best;
    }

    void run_task(Entry first) {
        std::vector<Entry> stack{first};
        Children ch;
        while (!stack.empty()) {
            const Entry e = stack.back();
            stack.pop_back();
            const int slot = omp_get_thread_num();  // tied task: fixed while it runs
            ThreadState& ts = m_threads[slot];
            if (!tracked(e.a, e.b)) {
                complete(e.parent, inline_subtree(e.a, e.b, e.ask, ts, slot), ts);
                continue;
            }
            const std::int64_t own = visit_pair(e.a, e.b, e.ask, ts, slot, ch);
            if (ch.count == 0) {
                complete(e.parent, own, ts);
                continue;
            }
            ts.frames.emplace_back();
            Frame* f = &ts.frames.back();
            f->a = e.a;
            f->b = e.b;
            f->parent = e.parent;
            f->work.store(own, std::memory_order_relaxed);
            f->pending.store(ch.count, std::memory_order_relaxed);

            std::array<std::int64_t, 4> est{0, 0, 0, 0};
            std::array<bool, 4> big{false, false, false, false};
            for (int i = 0; i < ch.count; ++i) {
                big[i] = tracked(ch.pair[i][0], ch.pair[i][1]);
                if (big[i]) est[i] = m_previous.lookup(ch.pair[i][0], ch.pair[i][1]);
            }
            const int now = pick_immediate(ch, e.a, e.b, est);
            for (int i = ch.count - 1; i >= 0; --i) {
                if (i == now) continue;
                const Entry c{ch.pair[i][0], ch.pair[i][1], f, ch.ask};
                const bool spawn = m_use_estimate ? est[i] >= m_threshold : big[i];
                if (spawn && m_parallel) {
                    ++ts.tasks;
#pragma omp task firstprivate(c)
                    run_task(c);
                } else {
                    stack.push_back(c);
                }
            }
            stack.push_back(Entry{ch.pair[now][0], ch.pair[now][1], f, ch.ask});
        }
    }

    const KDopBvh<K>& m_a;
    const KDopBvh<K>& m_b;
    bool m_self;
    const TraversalSettings& m_settings;
    const WorkEstimate& m_previous;
    const LeafVisitor& m_visit;
    const RegionCull* m_cull;
    std::vector<ThreadState> m_threads;
    bool m_parallel = false;
    bool m_ask_pairs;
    std::int64_t m_threshold;
    bool m_use_estimate;
};

template <int K>
TraversalStats run_traversal(const KDopBvh<K>& a, const KDopBvh<K>& b, bool self, const TraversalSettings& settings,
                             WorkEstimate& estimate, const LeafVisitor& visit, const RegionCull* cull = nullptr) {
    const auto start = std::chrono::steady_clock::now();
    const int slots = std::max(1, settings.threads);
    Traversal<K> t(a, b, self, settings, estimate, visit, slots, cull);
    const std::int64_t total = t.run();

    TraversalStats s;
    double abs_error = 0.0, tracked_actual = 0.0;
    std::vector<std::pair<std::uint64_t, std::int64_t>> records;
    for (ThreadState& ts : t.threads()) {
        s.bv_tests += ts.bv_tests;
        s.leaf_tests += ts.leaf_tests;
        s.culled_adjacent += ts.culled;
        s.culled_regions += ts.culled_regions;
        s.cull_work += ts.cull_work;
        s.tasks += ts.tasks;
        abs_error += ts.abs_error;
        tracked_actual += ts.tracked_actual;
        records.insert(records.end(), ts.records.begin(), ts.records.end());
    }
    s.actual_work = total;
    if (!estimate.empty()) {
        s.estimated_work = estimate.total();
        s.estimate_error = total > 0 ? static_cast<double>(s.estimated_work - total) / static_cast<double>(total) : 0.0;
        s.node_estimate_error = tracked_actual > 0.0 ? abs_error / tracked_actual : 0.0;
    }
    estimate.replace(std::move(records), total);
    s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return s;
}

template <int K>
std::vector<TrianglePair> collect(const KDopBvh<K>& a, const KDopBvh<K>& b, bool self, const TraversalSettings& settings,
                                  WorkEstimate& estimate, TraversalStats* stats, const RegionCull* cull = nullptr) {
    std::vector<std::vector<TrianglePair>> per_slot(std::max(1, settings.threads));
    const TraversalStats s = run_traversal<K>(
        a, b, self, settings, estimate, [&](int slot, Index f, Index g) { per_slot[slot].push_back({f, g}); }, cull);
    std::vector<TrianglePair> pairs;
    for (auto& v : per_slot) pairs.insert(pairs.end(), v.begin(), v.end());
    std::sort(pairs.begin(), pairs.end());
    if (stats) *stats = s;
    return pairs;
}

}  // namespace

template <int K>
TraversalStats traverse(const KDopBvh<K>& a, const KDopBvh<K>& b, const TraversalSettings& settings,
                        WorkEstimate& estimate, const LeafVisitor& visit) {
    return run_traversal<K>(a, b, false, settings, estimate, visit);
}

template <int K>
TraversalStats traverse_self(const KDopBvh<K>& a, const TraversalSettings& settings, WorkEstimate& estimate,
                             const LeafVisitor& visit, const RegionCull* cull) {
    return run_traversal<K>(a, a, true, settings, estimate, visit, cull);
}

template <int K>
std::vector<TrianglePair> candidate_pairs(const KDopBvh<K>& a, const KDopBvh<K>& b, const TraversalSettings& settings,
                                          WorkEstimate& estimate, TraversalStats* stats) {
    return collect<K>(a, b, false, settings, estimate, stats);
}

template <int K>
std::vector<TrianglePair> candidate_pairs_self(const KDopBvh<K>& a, const TraversalSettings& settings,
                                               WorkEstimate& estimate, TraversalStats* stats, const RegionCull* cull) {
    return collect<K>(a, a, true, settings, estimate, stats, cull);
}

#define MUSLIN_INSTANTIATE_TRAVERSAL(K)                                                                          \
    template TraversalStats traverse<K>(const KDopBvh<K>&, const KDopBvh<K>&, const TraversalSettings&,         \
                                        WorkEstimate&, const LeafVisitor&);                                     \
    template TraversalStats traverse_self<K>(const KDopBvh<K>&, const TraversalSettings&, WorkEstimate&,        \
                                             const LeafVisitor&, const RegionCull*);                            \
    template std::vector<TrianglePair> candidate_pairs<K>(const KDopBvh<K>&, const KDopBvh<K>&,                 \
                                                          const TraversalSettings&, WorkEstimate&, TraversalStats*); \
    template std::vector<TrianglePair> candidate_pairs_self<K>(const KDopBvh<K>&, const TraversalSettings&,     \
                                                               WorkEstimate&, TraversalStats*, const RegionCull*);
MUSLIN_INSTANTIATE_TRAVERSAL(18)
MUSLIN_INSTANTIATE_TRAVERSAL(26)
#undef MUSLIN_INSTANTIATE_TRAVERSAL

}  // namespace muslin
