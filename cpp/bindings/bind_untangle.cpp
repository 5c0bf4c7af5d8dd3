#include <string>
#include <vector>

#include "bindings.hpp"
#include "muslin/collision/untangle/triangle_intersection.hpp"
#include "muslin/collision/untangle/untangler.hpp"

namespace muslin::bindings {

namespace {

using PairRows = Eigen::Matrix<Index, Eigen::Dynamic, 3, Eigen::RowMajor>;

/// Pairs as rows (cloth triangle, other triangle, collider index or -1).
PairRows pair_rows(const Intersections& found) {
    PairRows out(static_cast<Index>(found.pairs.size()), 3);
    for (Index i = 0; i < out.rows(); ++i) out.row(i) << found.pairs[i].cloth, found.pairs[i].other, found.pairs[i].collider;
    return out;
}

std::vector<UntangleObstacle> obstacles_from(const py::list& colliders) {
    std::vector<UntangleObstacle> out;
    for (size_t i = 0; i < colliders.size(); ++i) {
        const py::tuple t = colliders[i].cast<py::tuple>();
        if (t.size() != 2) throw py::value_error("each collider must be a (vertices, triangles) pair");
        UntangleObstacle o;
        o.vertices = t[0].cast<MatX3>();
        o.triangles = index_rows(t[1], ("collider " + std::to_string(i) + " triangles").c_str());
        out.push_back(std::move(o));
    }
    return out;
}

std::array<Vec3, 3> triangle_from(const Eigen::Ref<const MatX3>& t, const char* what) {
    if (t.rows() != 3) throw py::value_error(std::string(what) + " must be a 3 x 3 array (one corner per row)");
    return {t.row(0).transpose(), t.row(1).transpose(), t.row(2).transpose()};
}

}  // namespace

void define_untangle(py::module_& m) {
    m.def("untangle",
          [](const MatX3& vertices, const MatX3& rest_vertices, const py::object& triangles, const py::list& colliders,
             const std::vector<Index>& fixed, int max_iterations, double gap_m, bool self_collision, int threads,
             int relax_iterations, double strain_tolerance) {
              UntangleSettings s;
              s.max_iterations = max_iterations;
              s.gap_m = gap_m;
              s.self_collision = self_collision;
              s.threads = threads;
              s.relax_iterations = relax_iterations;
              s.strain_tolerance = strain_tolerance;
              if (rest_vertices.rows() != vertices.rows())
                  throw py::value_error("rest_vertices must have one row per vertex");
              const MatX3i tris = index_rows(triangles, "triangles");
              const auto obstacles = obstacles_from(colliders);
              UntangleResult r;
              {
                  py::gil_scoped_release release;
                  Untangler untangler(rest_vertices, tris, obstacles, fixed, s);
                  r = untangler.untangle(vertices);
              }
              py::dict d;
              d["vertices"] = r.vertices;
              d["pairs_before"] = pair_rows(r.before);
              d["pairs_after"] = pair_rows(r.after);
              d["iterations"] = r.iterations;
              d["converged"] = r.converged;
              d["gap_kept"] = r.gap_kept;
              d["seconds"] = r.seconds;
              d["relax_passes"] = r.relax_passes;
              return d;
          },
          py::arg("vertices"), py::arg("rest_vertices"), py::arg("triangles"), py::arg("colliders"), py::arg("fixed"),
          py::arg("max_iterations"), py::arg("gap_m"), py::arg("self_collision"), py::arg("threads"),
          py::arg("relax_iterations"), py::arg("strain_tolerance"),
          "Engine side of muslin.untangle (use that: it validates the input). Returns a dict.");
    m.def("untangle_find_pairs",
          [](const MatX3& vertices, const py::object& triangles, const py::list& colliders, bool self_collision, int threads) {
              if (threads < 1) throw py::value_error("threads must be >= 1");
              const MatX3i tris = index_rows(triangles, "triangles");
              const auto obstacles = obstacles_from(colliders);
              Intersections found;
              {
                  py::gil_scoped_release release;
                  IntersectionFinder finder(vertices, tris, obstacles);
                  found = finder.find(vertices, self_collision, Parallelism{threads});
              }
              return pair_rows(found);
          },
          py::arg("vertices"), py::arg("triangles"), py::arg("colliders"), py::arg("self_collision") = true,
          py::arg("threads") = 1,
          "Intersecting triangle pairs as the untangler finds them: rows (cloth triangle, other, collider or -1).");
    m.def("contour_segment_gradient",
          [](const Eigen::Ref<const MatX3>& t0, const Eigen::Ref<const MatX3>& t1) -> py::object {
              double length;
              std::array<Vec3, 6> grad;
              if (!contour_segment_gradient(triangle_from(t0, "t0"), triangle_from(t1, "t1"), length, grad))
                  return py::none();
              MatX3 g(6, 3);
              for (int k = 0; k < 6; ++k) g.row(k) = grad[k].transpose();
              return py::make_tuple(length, g);
          },
          py::arg("t0"), py::arg("t1"),
          "Length of two triangles' intersection segment and its 6 x 3 gradient (t0's corners, then t1's); "
          "None unless exactly two edges properly cross.");
    m.def("triangle_crossings",
          [](const Eigen::Ref<const MatX3>& t0, const Eigen::Ref<const MatX3>& t1) {
              const TriangleIntersection hit = intersect_triangles(triangle_from(t0, "t0"), triangle_from(t1, "t1"));
              py::list out;
              for (int k = 0; k < hit.count; ++k) {
                  const auto& c = hit.crossings[k];
                  out.append(py::make_tuple(c.side, c.edge, Vec3(c.point)));
              }
              return out;
          },
          py::arg("t0"), py::arg("t1"),
          "Proper edge-triangle crossings of two triangles: (side, edge, point), edge k joins corners k, k+1.");
}

}  // namespace muslin::bindings
