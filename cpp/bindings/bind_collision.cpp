#include <algorithm>
#include <optional>
#include <string>

#include "bindings.hpp"
#include "muslin/collision/broad_phase/bvh.hpp"
#include "muslin/collision/broad_phase/curvature_cull.hpp"
#include "muslin/collision/narrow_phase/ccd.hpp"
#include "muslin/collision/narrow_phase/ccd_filter.hpp"
#include "muslin/collision/narrow_phase/detector.hpp"
#include "muslin/collision/narrow_phase/mesh_primitives.hpp"
#include "muslin/collision/narrow_phase/proximity.hpp"
#include "muslin/collision/broad_phase/traversal.hpp"
#include "muslin/collision/response/contact_coloring.hpp"

namespace muslin::bindings {

namespace {

using PairArray = py::array_t<Index>;

py::dict stats_dict(const TraversalStats& s) {
    py::dict d;
    d["bv_tests"] = s.bv_tests;
    d["leaf_tests"] = s.leaf_tests;
    d["culled_adjacent"] = s.culled_adjacent;
    d["culled_regions"] = s.culled_regions;
    d["cull_work"] = s.cull_work;
    d["tasks"] = s.tasks;
    d["actual_work"] = s.actual_work;
    d["estimated_work"] = s.estimated_work;
    d["estimate_error"] = s.estimate_error;
    d["node_estimate_error"] = s.node_estimate_error;
    d["traversal_seconds"] = s.seconds;
    return d;
}

PairArray pair_array(const std::vector<TrianglePair>& pairs) {
    PairArray out({static_cast<py::ssize_t>(pairs.size()), py::ssize_t(2)});
    auto o = out.mutable_unchecked<2>();
    for (size_t i = 0; i < pairs.size(); ++i) {
        o(i, 0) = pairs[i][0];
        o(i, 1) = pairs[i][1];
    }
    return out;
}

py::dict vt_dict(const std::vector<VertexTriangleContact>& c) {
    const auto n = static_cast<Index>(c.size());
    VecXi vertex(n), triangle(n);
    VecX distance(n), toi(n);
    MatX3 weights(n, 3), normal(n, 3);
    for (Index i = 0; i < n; ++i) {
        vertex[i] = c[i].vertex;
        triangle[i] = c[i].triangle;
        distance[i] = c[i].distance;
        toi[i] = c[i].toi;
        weights.row(i) = c[i].weights.transpose();
        normal.row(i) = c[i].normal.transpose();
    }
    py::dict d;
    d["vertex"] = vertex;
    d["triangle"] = triangle;
    d["distance"] = distance;
    d["toi"] = toi;
    d["weights"] = weights;
    d["normal"] = normal;
    return d;
}

py::dict ee_dict(const std::vector<EdgeEdgeContact>& c) {
    const auto n = static_cast<Index>(c.size());
    VecXi ea(n), eb(n);
    VecX distance(n), toi(n);
    Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor> weights(n, 2);
    MatX3 normal(n, 3);
    for (Index i = 0; i < n; ++i) {
        ea[i] = c[i].edge_a;
        eb[i] = c[i].edge_b;
        distance[i] = c[i].distance;
        toi[i] = c[i].toi;
        weights.row(i) = c[i].weights.transpose();
        normal.row(i) = c[i].normal.transpose();
    }
    py::dict d;
    d["edge_a"] = ea;
    d["edge_b"] = eb;
    d["distance"] = distance;
    d["toi"] = toi;
    d["weights"] = weights;
    d["normal"] = normal;
    return d;
}

TraversalSettings traversal_settings(SplitStrategy strategy, int threads, std::uint64_t seed, std::int64_t work_threshold) {
    if (threads < 1) throw py::value_error("threads must be >= 1.");
    TraversalSettings t;
    t.strategy = strategy;
    t.threads = threads;
    t.seed = seed;
    t.work_threshold = work_threshold;
    return t;
}

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// Row q of `boxes` (K/2 lower bounds, then K/2 upper bounds) as a k-DOP.
template <int K>
KDop<K> kdop_of(const RowMatrix& boxes, Index q, const char* what) {
    if (boxes.cols() != K)
        throw py::value_error(std::string(what) + " must have K = " + std::to_string(K) + " columns (K/2 lower bounds, "
                              "then K/2 upper bounds), got " + std::to_string(boxes.cols()) + ".");
    KDop<K> d;
    for (int a = 0; a < K / 2; ++a) {
        d.lo[a] = float_at_or_below(boxes(q, a));  // stored in float, rounded outwards (kdop.hpp)
        d.hi[a] = float_at_or_above(boxes(q, K / 2 + a));
    }
    return d;
}

/// Row-wise overlap of two box lists, with this build's test and with the scalar one.
template <int K>
py::tuple kdop_overlaps(const RowMatrix& a, const RowMatrix& b) {
    if (a.rows() != b.rows())
        throw py::value_error("boxes_a and boxes_b must have the same number of rows, got " + std::to_string(a.rows()) +
                              " and " + std::to_string(b.rows()) + ".");
    py::array_t<bool> test(a.rows()), scalar(a.rows());
    auto t = test.mutable_unchecked<1>();
    auto r = scalar.mutable_unchecked<1>();
    for (Index q = 0; q < static_cast<Index>(a.rows()); ++q) {
        const KDop<K> x = kdop_of<K>(a, q, "boxes_a"), y = kdop_of<K>(b, q, "boxes_b");
        t(q) = x.overlaps(y);
        r(q) = x.overlaps_scalar(y);
    }
    return py::make_tuple(test, scalar);
}

DetectionMode parse_mode(const std::string& mode) {
    if (mode == "proximity") return DetectionMode::proximity;
    if (mode == "continuous") return DetectionMode::continuous;
    throw py::value_error("mode must be 'proximity' or 'continuous', got '" + mode + "'.");
}

Vec3 point(const Eigen::Ref<const MatX3>& x, Index i) { return x.row(i).transpose(); }

void check_rows(const Eigen::Ref<const MatX3>& x, Index rows, const char* what) {
    if (x.rows() != rows) throw py::value_error(std::string(what) + " must be a " + std::to_string(rows) + " x 3 array.");
}

template <int K>
void define_bvh(py::module_& m, const char* name) {
    using Bvh = KDopBvh<K>;
    const TraversalSettings defaults;
    py::class_<Bvh>(m, name,
                    "k-DOP hierarchy over a mesh's triangles: tree built once, volumes refitted every step (swept when "
                    "vertices_end is given), each leaf grown by margin_m.")
        .def(py::init([](ConstRefX3 vertices, const py::object& triangles) {
                 return Bvh(vertices, index_rows(triangles, "KDopBvh triangles"));
             }),
             py::arg("vertices"), py::arg("triangles"))
        .def("refit",
             [](Bvh& b, const MatX3& x0, std::optional<MatX3> x1, double margin_m, int threads) {
                 if (threads < 1) throw py::value_error("threads must be >= 1.");
                 // The GIL stays held (here and in the traversals below): a hierarchy and a
                 // WorkEstimate are rewritten in place, so two Python threads sharing one must
                 // take turns rather than race (docs/reliability.md, thread rules).
                 b.refit(x0, x1 ? *x1 : x0, margin_m, Parallelism{threads});
             },
             py::arg("vertices"), py::arg("vertices_end") = py::none(), py::arg("margin_m") = 0.0, py::arg("threads") = 1)
        .def_property_readonly_static("k", [](py::object) { return K; })
        .def_property_readonly("num_nodes", &Bvh::num_nodes)
        .def_property_readonly("num_triangles", &Bvh::num_triangles)
        .def_property_readonly("margin_m", &Bvh::margin)
        .def_property_readonly("last_refit_seconds", &Bvh::last_refit_seconds)
        .def("overlapping_leaves",
             [](const Bvh& b, const RowMatrix& boxes) {
                 // Each box's leaves, as the incremental CCD queries them (KDopBvh::for_each_overlap).
                 std::vector<TrianglePair> pairs;
                 for (Index q = 0; q < static_cast<Index>(boxes.rows()); ++q)
                     b.for_each_overlap(kdop_of<K>(boxes, q, "boxes"), [&](Index f) { pairs.push_back({q, f}); });
                 std::sort(pairs.begin(), pairs.end());
                 return pair_array(pairs);
             },
             py::arg("boxes"),
             "Leaves whose volume overlaps each query box (rows: K/2 lower then K/2 upper bounds, rounded outwards to "
             "float): (box, triangle) pairs, sorted.")
        .def("leaf_volumes",
             [](const Bvh& b) {
                 // #F x K: columns [lo_0 .. lo_{K/2-1}, hi_0 .. hi_{K/2-1}] of each triangle's leaf.
                 Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> out(b.num_triangles(), K);
                 for (Index f = 0; f < b.num_triangles(); ++f) {
                     const auto& v = b.volume(b.leaf_of(f));
                     for (int a = 0; a < K / 2; ++a) {
                         out(f, a) = v.lo[a];
                         out(f, K / 2 + a) = v.hi[a];
                     }
                 }
                 return out;
             },
             "Leaf k-DOPs, #F x K: the K/2 lower bounds then the K/2 upper bounds.");

    m.def("candidate_pairs",
          [](const Bvh& a, const Bvh& b, WorkEstimate& estimate, SplitStrategy strategy, int threads, std::uint64_t seed,
             std::int64_t work_threshold) {
              const TraversalSettings s = traversal_settings(strategy, threads, seed, work_threshold);
              TraversalStats stats;
              std::vector<TrianglePair> pairs;
              pairs = candidate_pairs(a, b, s, estimate, &stats);
              return py::make_tuple(pair_array(pairs), stats_dict(stats));
          },
          py::arg("bvh_a"), py::arg("bvh_b"), py::arg("estimate"), py::arg("strategy") = defaults.strategy,
          py::arg("threads") = defaults.threads, py::arg("seed") = defaults.seed,
          py::arg("work_threshold") = defaults.work_threshold,
          "Overlapping leaf pairs (triangle of a, triangle of b), sorted; returns (pairs #P x 2, stats).");
    m.def("candidate_pairs_self",
          [](const Bvh& a, WorkEstimate& estimate, SplitStrategy strategy, int threads, std::uint64_t seed,
             std::int64_t work_threshold, const CurvatureCull* curvature, double clearance_m) {
              const TraversalSettings s = traversal_settings(strategy, threads, seed, work_threshold);
              TraversalStats stats;
              std::vector<TrianglePair> pairs;
              if (curvature && curvature->num_nodes() != a.num_nodes())
                  throw py::value_error("curvature was built for another hierarchy; build CurvatureCull from this KDopBvh.");
              const RegionCull flat = curvature ? curvature->culling(clearance_m) : RegionCull{};
              pairs = candidate_pairs_self(a, s, estimate, &stats, curvature ? &flat : nullptr);
              return py::make_tuple(pair_array(pairs), stats_dict(stats));
          },
          py::arg("bvh"), py::arg("estimate"), py::arg("strategy") = defaults.strategy, py::arg("threads") = defaults.threads,
          py::arg("seed") = defaults.seed, py::arg("work_threshold") = defaults.work_threshold,
          py::arg("curvature") = py::none(), py::arg("clearance_m") = 0.0,
          "Overlapping leaf pairs (f, g), f < g, of triangles sharing no vertex, sorted; returns (pairs, stats).");

    auto detect = [](const MeshPrimitives* pa, const Bvh* ba, const MatX3& xa0, std::optional<MatX3> xa1,
                     const MeshPrimitives* pb, const Bvh* bb, const MatX3* xb0, std::optional<MatX3> xb1,
                     double thickness_m, const std::string& mode, WorkEstimate& estimate, SplitStrategy strategy, int threads,
                     std::uint64_t seed, std::int64_t work_threshold, const CurvatureCull* curvature = nullptr,
                     const FeaturePairMasks* skipped_pairs = nullptr, const std::vector<double>* vertex_reach = nullptr,
                     const MatX3* reach_velocities = nullptr, double reach_base_m = 0.0, double reach_time_s = 0.0) {
        DetectionSettings s;
        s.curvature = curvature;
        s.skipped_pairs = skipped_pairs;
        s.vertex_reach = vertex_reach;
        s.reach_velocities = reach_velocities;
        s.reach_base_m = reach_base_m;
        s.reach_time_s = reach_time_s;
        s.mode = parse_mode(mode);
        s.thickness_m = thickness_m;
        s.traversal = traversal_settings(strategy, threads, seed, work_threshold);
        if (s.mode == DetectionMode::continuous && (!xa1 || (pb && !xb1)))
            throw py::value_error("mode='continuous' needs the end-of-step positions (vertices_end) of every mesh.");
        const MatX3& a1 = xa1 ? *xa1 : xa0;
        const CollisionMeshView<K> va{*pa, *ba, xa0, a1};
        DetectionStats stats;
        ContactSet c;
        if (pb) {
            const MatX3& b1 = xb1 ? *xb1 : *xb0;
            const CollisionMeshView<K> vb{*pb, *bb, *xb0, b1};
            c = detect_contacts(va, vb, s, estimate, &stats);
        } else {
            c = detect_self_contacts(va, s, estimate, &stats);
        }
        py::dict st = stats_dict(stats.traversal);
        st["vertex_triangle_tests"] = stats.vertex_triangle_tests;
        st["edge_edge_tests"] = stats.edge_edge_tests;
        st["sort_seconds"] = stats.sort_seconds;
        st["filtered_tests"] = stats.filtered_tests;
        st["skipped_pairs"] = stats.skipped_pairs;
        st["separated_pairs"] = stats.separated_pairs;
        py::dict out;
        out["vt"] = vt_dict(c.vt);
        out["tv"] = vt_dict(c.tv);
        out["ee"] = ee_dict(c.ee);
        out["stats"] = st;
        return out;
    };
    m.def("detect_contacts",
          [detect](const MeshPrimitives& pa, const Bvh& ba, const MatX3& xa, const MeshPrimitives& pb, const Bvh& bb,
                   const MatX3& xb, double thickness_m, const std::string& mode, WorkEstimate& estimate,
                   std::optional<MatX3> xa_end, std::optional<MatX3> xb_end, SplitStrategy strategy, int threads,
                   std::uint64_t seed, std::int64_t work_threshold) {
              return detect(&pa, &ba, xa, xa_end, &pb, &bb, &xb, xb_end, thickness_m, mode, estimate, strategy, threads,
                            seed, work_threshold);
          },
          py::arg("primitives_a"), py::arg("bvh_a"), py::arg("vertices_a"), py::arg("primitives_b"), py::arg("bvh_b"),
          py::arg("vertices_b"), py::arg("thickness_m"), py::arg("mode"), py::arg("estimate"),
          py::arg("vertices_a_end") = py::none(), py::arg("vertices_b_end") = py::none(), py::arg("strategy") = defaults.strategy,
          py::arg("threads") = defaults.threads, py::arg("seed") = defaults.seed,
          py::arg("work_threshold") = defaults.work_threshold,
          "Contacts between two meshes: dict with 'vt' (vertex of a, triangle of b), 'tv', 'ee' and 'stats'.");
    m.def("detect_self_contacts",
          [detect](const MeshPrimitives& pa, const Bvh& ba, const MatX3& xa, double thickness_m, const std::string& mode,
                   WorkEstimate& estimate, std::optional<MatX3> xa_end, SplitStrategy strategy, int threads,
                   std::uint64_t seed, std::int64_t work_threshold, const CurvatureCull* curvature,
                   const FeaturePairMasks* skipped_pairs, std::optional<std::vector<double>> vertex_reach,
                   std::optional<MatX3> reach_velocities, double reach_base_m, double reach_time_s) {
              if (vertex_reach.has_value() != reach_velocities.has_value())
                  throw py::value_error("detect_self_contacts: give vertex_reach and reach_velocities together.");
              const std::vector<double>* reach = vertex_reach ? &*vertex_reach : nullptr;
              const MatX3* velocities = reach_velocities ? &*reach_velocities : nullptr;
              if constexpr (K != Bvh::k) {
                  if (curvature) throw py::value_error("curvature culling works on KDopBvh (K = 18) hierarchies only.");
                  return detect(&pa, &ba, xa, xa_end, nullptr, nullptr, nullptr, std::nullopt, thickness_m, mode,
                                estimate, strategy, threads, seed, work_threshold, nullptr, skipped_pairs, reach,
                                velocities, reach_base_m, reach_time_s);
              } else {
                  return detect(&pa, &ba, xa, xa_end, nullptr, nullptr, nullptr, std::nullopt, thickness_m, mode,
                                estimate, strategy, threads, seed, work_threshold, curvature, skipped_pairs, reach,
                                velocities, reach_base_m, reach_time_s);
              }
          },
          py::arg("primitives"), py::arg("bvh"), py::arg("vertices"), py::arg("thickness_m"), py::arg("mode"),
          py::arg("estimate"), py::arg("vertices_end") = py::none(), py::arg("strategy") = defaults.strategy,
          py::arg("threads") = defaults.threads, py::arg("seed") = defaults.seed,
          py::arg("work_threshold") = defaults.work_threshold, py::arg("curvature") = py::none(),
          py::arg("skipped_pairs") = py::none(), py::arg("vertex_reach") = py::none(),
          py::arg("reach_velocities") = py::none(), py::arg("reach_base_m") = 0.0, py::arg("reach_time_s") = 0.0,
          "Self contacts of one mesh: dict with 'vt', 'ee' and 'stats'.  curvature: a CurvatureCull built on "
          "this hierarchy and refitted for the same positions skips regions that cannot touch themselves; "
          "skipped_pairs: a FeaturePairMasks whose feature pairs are left out of the exact tests.  vertex_reach (#V) "
          "and reach_velocities (#V x 3): proximity reports a pair only within min(thickness_m, reach_base_m + "
          "reach_time_s * max |v_i - v_j| over a vertex of each side + its vertices' largest vertex_reach).");
}

}  // namespace

void define_collision(py::module_& m) {
    py::enum_<SplitStrategy>(m, "SplitStrategy", "How a traversal turns stack entries into tasks (paper sec. 5.2).")
        .value("leftmost", SplitStrategy::leftmost)
        .value("randomized", SplitStrategy::randomized)
        .value("work_estimate", SplitStrategy::work_estimate);

    py::class_<WorkEstimate>(m, "WorkEstimate", "Per node pair test counts of the last traversal; one per pair of hierarchies.")
        .def(py::init<>())
        .def_property_readonly("size", &WorkEstimate::size)
        .def_property_readonly("total", &WorkEstimate::total)
        .def("lookup", &WorkEstimate::lookup, py::arg("node_a"), py::arg("node_b"))
        .def("clear", &WorkEstimate::clear);

    py::class_<MeshPrimitives>(m, "MeshPrimitives", "Unique edges and per-triangle edge ids of a triangle list.")
        .def(py::init([](const py::object& triangles) { return MeshPrimitives(index_rows(triangles, "MeshPrimitives triangles")); }),
             py::arg("triangles"))
        .def_property_readonly("edges",
                               [](const MeshPrimitives& p) {
                                   Eigen::Matrix<Index, Eigen::Dynamic, 2, Eigen::RowMajor> out(p.edges().size(), 2);
                                   for (size_t i = 0; i < p.edges().size(); ++i) {
                                       out(i, 0) = p.edges()[i][0];
                                       out(i, 1) = p.edges()[i][1];
                                   }
                                   return out;
                               })
        .def_property_readonly("triangle_edges", [](const MeshPrimitives& p) {
            MatX3i out(p.num_triangles(), 3);
            for (Index f = 0; f < p.num_triangles(); ++f)
                for (int k = 0; k < 3; ++k) out(f, k) = p.triangle_edges(f)[k];
            return out;
        });

    py::class_<FeaturePairMasks>(m, "FeaturePairMasks",
                                 "Per triangle pair (f < g) a 15-bit mask of feature pairs a self pass leaves out: bit c "
                                 "vertex c of f vs g, bit 3 + c vertex c of g vs f, bit 6 + 3 i + j edge i of f vs edge j of "
                                 "g (MeshPrimitives' vertex and edge orders).")
        .def(py::init([](const Eigen::Matrix<Index, Eigen::Dynamic, 2, Eigen::RowMajor>& pairs,
                             const Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1>& masks, Index num_triangles) {
                 if (pairs.rows() != masks.size())
                     throw py::value_error("FeaturePairMasks: pairs must be #P x 2 with one mask per pair.");
                 std::vector<std::pair<std::array<Index, 2>, FeaturePairMasks::Mask>> list;
                 for (Index i = 0; i < pairs.rows(); ++i) {
                     if (!(masks[i] >= 0 && masks[i] <= FeaturePairMasks::kAll))
                         throw py::value_error("FeaturePairMasks: masks are 15-bit values (0 to 32767).");
                     list.push_back({{pairs(i, 0), pairs(i, 1)}, static_cast<FeaturePairMasks::Mask>(masks[i])});
                 }
                 return FeaturePairMasks(std::move(list), num_triangles);
             }),
             py::arg("pairs"), py::arg("masks"), py::arg("num_triangles"))
        .def("find", &FeaturePairMasks::find, py::arg("f"), py::arg("g"))
        .def_property_readonly("size", &FeaturePairMasks::size);

    m.def(
        "color_contacts",
        [](Index num_vertices, const Eigen::Matrix<Index, Eigen::Dynamic, 4, Eigen::RowMajor>& vertices, int threads,
           const std::string& order) {
            if (num_vertices < 0) throw py::value_error("color_contacts: num_vertices must be >= 0.");
            if (order != "greedy" && order != "kept")
                throw py::value_error("color_contacts: order must be 'greedy' or 'kept', not '" + order + "'.");
            if (vertices.size() > 0 && vertices.minCoeff() < -1)
                throw py::value_error("color_contacts: vertex ids are >= 0, or -1 for an unused entry.");
            ContactColoring coloring;
            coloring.build(num_vertices, static_cast<Index>(vertices.rows()), [&](Index c) {
                return ContactColoring::Vertices{vertices(c, 0), vertices(c, 1), vertices(c, 2), vertices(c, 3)};
            }, order == "kept" ? ContactColoring::Order::kept : ContactColoring::Order::greedy);
            // The sweep itself, recording the order each thread applied its contacts in.
            std::vector<Index> color_of(vertices.rows(), -1);
            for (Index k = 0; k < coloring.num_colors(); ++k) {
                const auto [begin, end] = coloring.color_range(k);
                for (Index i = begin; i < end; ++i) color_of[coloring.contacts()[i]] = k;
            }
            std::vector<int> visits(vertices.rows(), 0);
            CollisionStats stats;
            coloring.for_each(Parallelism{threads}, [&](Index c) { ++visits[c]; }, stats);
            py::dict out;
            out["color"] = color_of;
            out["order"] = coloring.contacts();
            out["colors"] = coloring.num_colors();
            out["visits"] = visits;
            out["parallel"] = stats.parallel_sweeps > 0;
            return out;
        },
        py::arg("num_vertices"), py::arg("vertices"), py::arg("threads") = 1, py::arg("order") = "greedy",
        "Coloring of contacts (#C x 4 vertex ids, -1 unused) in their order, as the impulse sweeps use it ('greedy': "
        "smallest free color; 'kept': each vertex's contacts in list order): "
        "dict with 'color' per contact, 'order' (contacts by color), 'colors', and of one sweep 'visits' per "
        "contact and 'parallel' (whether a team ran it).");

    py::class_<CurvatureCull>(m, "CurvatureCull",
                              "Normal cones and contours of a KDopBvh's nodes (self-collision culling by curvature, "
                              "Volino & Magnenat-Thalmann 1994): keeps a reference to the hierarchy.  rest: the "
                              "mesh's rest shape (contour neighbours are read there), also the first refit.")
        .def(py::init([](const KDopBvh<18>& bvh, const MeshPrimitives& primitives, ConstRefX3 rest) {
                 if (primitives.num_triangles() != bvh.num_triangles())
                     throw py::value_error("CurvatureCull: primitives and hierarchy were built from different triangle lists.");
                 if (rest.rows() != bvh.num_vertices())
                     throw py::value_error("CurvatureCull: rest must be a #V x 3 array for the hierarchy's mesh.");
                 return std::make_unique<CurvatureCull>(bvh, primitives, rest);
             }),
             py::arg("bvh"), py::arg("primitives"), py::arg("rest"), py::keep_alive<1, 2>())
        .def("refit",
             [](CurvatureCull& c, const MatX3& x0, std::optional<MatX3> x1) {
                 if (x0.rows() != c.num_vertices() || (x1 && x1->rows() != c.num_vertices()))
                     throw py::value_error("CurvatureCull.refit: positions must be #V x 3 arrays for the hierarchy's mesh.");
                 c.refit(x0, x1 ? *x1 : x0);
             },
             py::arg("vertices"), py::arg("vertices_end") = py::none())
        .def("region_is_flat", [](const CurvatureCull& c, Index node, double clearance_m) {
                 if (node < 0 || node >= c.num_nodes()) throw py::value_error("node is out of range");
                 return c.region_is_flat(node, clearance_m);
             }, py::arg("node"), py::arg("clearance_m") = 0.0)
        .def("contour", [](const CurvatureCull& c, Index node) {
                 if (node < 0 || node >= c.num_nodes()) throw py::value_error("node is out of range");
                 const std::vector<Index> loop = c.contour(node);
                 return VecXi(Eigen::Map<const VecXi>(loop.data(), static_cast<Index>(loop.size())));
             }, py::arg("node"), "The node's boundary loop (vertex ids in order); empty unless its region is a disk.")
        .def("cone_cos", &CurvatureCull::cone_cos, py::arg("node"))
        .def_property_readonly("num_nodes", &CurvatureCull::num_nodes)
        .def_property_readonly("num_disk_nodes", &CurvatureCull::num_disk_nodes);

    define_bvh<18>(m, "KDopBvh");
    define_bvh<26>(m, "KDopBvh26");

    m.def("point_triangle_proximity",
          [](const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
              const PointTriangleProximity r = point_triangle_proximity(p, a, b, c);
              return py::make_tuple(r.distance, r.weights, r.normal);
          },
          py::arg("p"), py::arg("a"), py::arg("b"), py::arg("c"), "Returns (distance, weights of a, b, c, unit normal).");
    m.def("edge_edge_proximity",
          [](const Vec3& p0, const Vec3& p1, const Vec3& q0, const Vec3& q1) {
              const EdgeEdgeProximity r = edge_edge_proximity(p0, p1, q0, q1);
              return py::make_tuple(r.distance, r.weights, r.normal, r.parallel);
          },
          py::arg("p0"), py::arg("p1"), py::arg("q0"), py::arg("q1"), "Returns (distance, (s, t), unit normal, parallel).");
    m.def("vertex_triangle_ccd",
          [](const MatX3& x0, const MatX3& x1, double thickness_m) -> py::object {
              check_rows(x0, 4, "x0 (rows p, a, b, c)");
              check_rows(x1, 4, "x1 (rows p, a, b, c)");
              const auto r = vertex_triangle_ccd(point(x0, 0), point(x0, 1), point(x0, 2), point(x0, 3), point(x1, 0),
                                                 point(x1, 1), point(x1, 2), point(x1, 3), thickness_m);
              if (!r) return py::none();
              return py::make_tuple(r->toi, r->weights, r->normal, r->distance);
          },
          py::arg("x0"), py::arg("x1"), py::arg("thickness_m"),
          "x0, x1: 4 x 3 rows p, a, b, c at the step's start and end.  Returns None or (toi, weights, normal, distance).");
    m.def("edge_edge_ccd",
          [](const MatX3& x0, const MatX3& x1, double thickness_m) -> py::object {
              check_rows(x0, 4, "x0 (rows p0, p1, q0, q1)");
              check_rows(x1, 4, "x1 (rows p0, p1, q0, q1)");
              const auto r = edge_edge_ccd(point(x0, 0), point(x0, 1), point(x0, 2), point(x0, 3), point(x1, 0),
                                           point(x1, 1), point(x1, 2), point(x1, 3), thickness_m);
              if (!r) return py::none();
              return py::make_tuple(r->toi, r->weights, r->normal, r->distance);
          },
          py::arg("x0"), py::arg("x1"), py::arg("thickness_m"),
          "x0, x1: 4 x 3 rows p0, p1, q0, q1 at the step's start and end.  Returns None or (toi, (s, t), normal, distance).");
    m.def("vertex_triangle_may_collide",
          [](const MatX3& x0, const MatX3& x1, double thickness_m) {
              check_rows(x0, 4, "x0 (rows p, a, b, c)");
              check_rows(x1, 4, "x1 (rows p, a, b, c)");
              return vertex_triangle_may_collide(point(x0, 0), point(x0, 1), point(x0, 2), point(x0, 3), point(x1, 0),
                                                 point(x1, 1), point(x1, 2), point(x1, 3), thickness_m);
          },
          py::arg("x0"), py::arg("x1"), py::arg("thickness_m"),
          "The conservative CCD filters (as vertex_triangle_ccd's arguments): False only where it finds no impact.");
    m.def("edge_edge_may_collide",
          [](const MatX3& x0, const MatX3& x1, double thickness_m) {
              check_rows(x0, 4, "x0 (rows p0, p1, q0, q1)");
              check_rows(x1, 4, "x1 (rows p0, p1, q0, q1)");
              return edge_edge_may_collide(point(x0, 0), point(x0, 1), point(x0, 2), point(x0, 3), point(x1, 0),
                                           point(x1, 1), point(x1, 2), point(x1, 3), thickness_m);
          },
          py::arg("x0"), py::arg("x1"), py::arg("thickness_m"),
          "The conservative CCD filters (as edge_edge_ccd's arguments): False only where it finds no impact.");
    m.attr("kdop_overlap_kernel") = kKdopOverlap;  // "avx2" or "scalar" (broad_phase/kdop.hpp)
    m.def(
        "kdop_overlaps",
        [](const RowMatrix& a, const RowMatrix& b) {
            if (a.cols() == 18) return kdop_overlaps<18>(a, b);
            if (a.cols() == 26) return kdop_overlaps<26>(a, b);
            throw py::value_error("boxes must have 18 or 26 columns (K/2 lower bounds, then K/2 upper bounds), got " +
                                  std::to_string(a.cols()) + ".");
        },
        py::arg("boxes_a"), py::arg("boxes_b"),
        "Row-wise k-DOP overlap (closed slabs) of two #N x K box lists, each bound first rounded outwards to float "
        "as the hierarchies store it: (this build's test, the scalar test), each #N bools.  The build's test is "
        "kdop_overlap_kernel.");
    m.def("cubic_roots_in_unit_interval",
          [](const std::array<double, 4>& c, double tangent_tolerance) {
              std::array<double, 5> roots;
              const int n = cubic_roots_in_unit_interval(c, tangent_tolerance, roots);
              return std::vector<double>(roots.begin(), roots.begin() + n);
          },
          py::arg("coefficients"), py::arg("tangent_tolerance") = 0.0,
          "Roots in [0, 1] of c0 + c1 t + c2 t^2 + c3 t^3, ascending.");
}

}  // namespace muslin::bindings
