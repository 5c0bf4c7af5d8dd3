#include "bindings.hpp"
#include <chrono>
#include <memory>
#include <mutex>
#include <optional>
#include <tuple>
#include <variant>

#include "muslin/linalg/amg.hpp"
#include "muslin/linalg/block_inverse.hpp"
#include "muslin/linalg/block_kernels.hpp"
#include "muslin/linalg/direct_solve.hpp"
#include "muslin/linalg/kernel_timing.hpp"
#include "muslin/linalg/pcg.hpp"

namespace muslin::bindings {

namespace {

/// Optional cloth-cloth couplings for the solve's operator (stencil_couplings.hpp), as arrays in
/// solver order: rows (m, 4), weights (m, 4), normals (m, 3), coefficients (m,), lumped (m, 4).
using CouplingArrays = std::tuple<Eigen::Matrix<Index, Eigen::Dynamic, 4, Eigen::RowMajor>,
                                  Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>, MatX3, VecX,
                                  Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>>;

std::unique_ptr<StencilCouplings> couplings_from(const std::optional<CouplingArrays>& arrays, Index num_rows) {
    if (!arrays) return nullptr;
    const auto& [rows, weights, normals, coefficients, lumped] = *arrays;
    const Index m = static_cast<Index>(rows.rows());
    if (weights.rows() != m || normals.rows() != m || coefficients.size() != m || lumped.rows() != m)
        throw std::invalid_argument("couplings: rows, weights, normals, coefficients and lumped need one row per term");
    std::vector<CouplingTerm> terms(m);
    for (Index p = 0; p < m; ++p) {
        for (int q = 0; q < 4; ++q)
            terms[p].row[q] = rows(p, q), terms[p].weight[q] = weights(p, q), terms[p].lumped[q] = lumped(p, q);
        terms[p].normal = normals.row(p).transpose();
        terms[p].coefficient = coefficients[p];
    }
    auto out = std::make_unique<StencilCouplings>();
    out->assign(std::move(terms), num_rows);
    return out;
}

template <typename Real>
py::tuple run_pcg(const PartitionedMatrix<Real>& A, const VecX& b, VecX x, const std::vector<char>& mask,
                  PreconditionerKind kind, double omega, double tolerance, int max_iterations, int threads,
                  const StencilCouplings* couplings) {
    const Parallelism par{threads};
    SsorSplitting<Real> M(kind, omega);
    PcgTimers timers;
    PcgResult r;
    {
        py::gil_scoped_release release;
        setup_preconditioner(M, A, par);
        r = pcg(A, M, b, x, mask, PcgSettings{tolerance, max_iterations}, par, timers, couplings);
    }
    return py::make_tuple(x, r.iterations, r.relative_residual, r.converged);
}

/// The AMG hierarchy and the matrix it preconditions, in either storage precision (tests, benchmarks).
class PyAmg {
public:
    PyAmg(const PartitionedMatrix<double>& A, const std::vector<bool>& free_mask, const MatX3& positions_user,
          bool single_precision, const AmgSettings& settings, int threads)
        : m_mask(free_mask.begin(), free_mask.end()) {
        const Index n = A.num_rows();
        if (Index(m_mask.size()) != n || positions_user.rows() != n)
            throw std::invalid_argument("AmgPreconditioner: free_mask and positions need num_rows entries");
        const auto& old_of_new = A.pattern().decomposition().old_of_new();
        MatX3 positions(n, 3);
        for (Index i = 0; i < n; ++i) positions.row(i) = positions_user.row(old_of_new[i]);
        const auto start = std::chrono::steady_clock::now();
        py::gil_scoped_release release;
        m_double = std::make_unique<PartitionedMatrix<double>>(A);
        m_float = std::make_unique<PartitionedMatrix<float>>(A);
        const Parallelism par{threads};
        if (single_precision)
            m_float_amg = std::make_unique<AmgPreconditioner<float>>(*m_float, m_mask, positions, settings, par);
        else
            m_double_amg = std::make_unique<AmgPreconditioner<double>>(*m_double, m_mask, positions, settings, par);
        m_setup_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    }

    /// f(matrix the hierarchy was built from, hierarchy)
    template <typename F>
    auto visit(F&& f) const {
        return m_double_amg ? f(*m_double, *m_double_amg) : f(*m_float, *m_float_amg);
    }
    /// visit() under the lock, for the inspectors below, which read what refresh rewrites.
    template <typename F>
    auto inspect(F&& f) const {
        const std::lock_guard<std::mutex> lock(m_in_use);
        return visit(std::forward<F>(f));
    }
    const TeamPreconditioner& preconditioner() const {
        if (m_double_amg) return *m_double_amg;
        return *m_float_amg;
    }

    void refresh(const PartitionedMatrix<double>& A, int threads, bool reuse_spectral_radius) {
        const auto start = std::chrono::steady_clock::now();
        py::gil_scoped_release release;
        const std::lock_guard<std::mutex> lock(m_in_use);
        *m_double = A;
        *m_float = PartitionedMatrix<float>(A);
        if (m_double_amg) m_double_amg->refresh_values(*m_double, Parallelism{threads}, reuse_spectral_radius);
        else m_float_amg->refresh_values(*m_float, Parallelism{threads}, reuse_spectral_radius);
        m_setup_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    }

    void refresh_fine(const PartitionedMatrix<double>& A, int threads) {
        py::gil_scoped_release release;
        const std::lock_guard<std::mutex> lock(m_in_use);
        *m_double = A;
        *m_float = PartitionedMatrix<float>(A);
        if (m_double_amg) m_double_amg->refresh_fine_values(*m_double, Parallelism{threads});
        else m_float_amg->refresh_fine_values(*m_float, Parallelism{threads});
    }

    VecX apply(const VecX& r, int threads) const {
        return visit([&](const auto& A, const auto& M) {
            if (r.size() != 3 * A.num_rows()) throw std::invalid_argument("apply: r needs 3 * num_rows entries");
            VecX z = VecX::Zero(r.size());
            py::gil_scoped_release release;
            const std::lock_guard<std::mutex> lock(m_in_use);
            run_team(Parallelism{threads}, M.num_parts(), [&](const Team& team) { M.apply(team, r, z); });
            return z;
        });
    }

    /// PCG on the setup's matrix, stored in double or (float_operator) float; the hierarchy keeps its precision.
    /// With `other`, CG runs on that matrix (same pattern) with this hierarchy: a stale preconditioner.
    py::tuple solve(const VecX& b, VecX x, double tolerance, int max_iterations, int threads, bool float_operator,
                    const PartitionedMatrix<double>* other = nullptr,
                    const std::optional<CouplingArrays>& coupling_arrays = std::nullopt) const {
        if (b.size() != 3 * m_double->num_rows() || x.size() != b.size())
            throw std::invalid_argument("solve: b and x0 need 3 * num_rows entries");
        const auto couplings_owned = couplings_from(coupling_arrays, m_double->num_rows());
        const StencilCouplings* couplings = couplings_owned.get();
        if (other) {
            if (other->num_rows() != m_double->num_rows() || other->pattern().num_parts() != m_double->pattern().num_parts())
                throw std::invalid_argument("solve: A must have the setup matrix's size and parts");
            PcgTimers timers;
            PcgResult r;
            {
                py::gil_scoped_release release;
                const std::lock_guard<std::mutex> lock(m_in_use);
                const PcgSettings settings{tolerance, max_iterations};
                if (float_operator)
                    r = pcg_preconditioned(PartitionedMatrix<float>(*other), preconditioner(), b, x, m_mask, settings,
                                           Parallelism{threads}, timers, couplings);
                else
                    r = pcg_preconditioned(*other, preconditioner(), b, x, m_mask, settings, Parallelism{threads}, timers,
                                           couplings);
            }
            return py::make_tuple(x, r.iterations, r.relative_residual, r.converged);
        }
        PcgTimers timers;
        PcgResult r;
        {
            py::gil_scoped_release release;
            const std::lock_guard<std::mutex> lock(m_in_use);
            const PcgSettings settings{tolerance, max_iterations};
            if (float_operator)
                r = pcg_preconditioned(*m_float, preconditioner(), b, x, m_mask, settings, Parallelism{threads}, timers,
                                       couplings);
            else
                r = pcg_preconditioned(*m_double, preconditioner(), b, x, m_mask, settings, Parallelism{threads}, timers,
                                       couplings);
        }
        return py::make_tuple(x, r.iterations, r.relative_residual, r.converged);
    }

    double setup_seconds() const { return m_setup_seconds; }

private:
    /// The V-cycle works in per-level scratch vectors and refresh rewrites the hierarchy, so calls
    /// from two Python threads (the GIL is released) take turns on this lock instead of racing.
    mutable std::mutex m_in_use;
    std::vector<char> m_mask;
    std::unique_ptr<PartitionedMatrix<double>> m_double;
    std::unique_ptr<PartitionedMatrix<float>> m_float;
    std::unique_ptr<AmgPreconditioner<double>> m_double_amg;
    std::unique_ptr<AmgPreconditioner<float>> m_float_amg;
    double m_setup_seconds = 0.0;
};

template <typename M>
int check_level(const M& amg, int l, bool needs_coarser = false) {
    if (l < 0 || l >= amg.num_levels() - (needs_coarser ? 1 : 0)) throw py::index_error("AMG level out of range");
    return l;
}

AmgSettings amg_settings(double strength_threshold, int max_levels, Index coarse_dofs, int sweeps,
                         const std::string& smoother, int chebyshev_degree, bool filtered_smoothing = true,
                         bool filtered_operator = AmgSettings{}.filtered_operator,
                         int cycle_index = AmgSettings{}.cycle_index,
                         double prolongator_weight = AmgSettings{}.prolongator_weight,
                         bool rotations = AmgSettings{}.rotations,
                         double filter_threshold = AmgSettings{}.filter_threshold) {
    AmgSettings s;
    s.filter_threshold = filter_threshold;
    if (cycle_index < 1 || cycle_index > 3) throw std::invalid_argument("AMG: cycle_index must be 1 (V), 2 (W) or 3");
    if (!(prolongator_weight >= 0.0 && prolongator_weight < 2.0))
        throw std::invalid_argument("AMG: prolongator_weight must be in [0, 2)");
    s.cycle_index = cycle_index;
    s.prolongator_weight = prolongator_weight;
    s.rotations = rotations;
    s.filtered_smoothing = filtered_smoothing;
    s.filtered_operator = filtered_operator;
    if (smoother == "gauss_seidel") s.smoother = AmgSmoother::gauss_seidel;
    else if (smoother == "chebyshev") s.smoother = AmgSmoother::chebyshev;
    else throw std::invalid_argument("AMG smoother must be 'gauss_seidel' or 'chebyshev'");
    if (chebyshev_degree < 1) throw std::invalid_argument("AMG: chebyshev_degree must be >= 1");
    s.chebyshev_degree = chebyshev_degree;
    s.strength_threshold = strength_threshold;
    s.max_levels = max_levels;
    s.coarse_dofs = coarse_dofs;
    s.sweeps = sweeps;
    if (sweeps < 1 || max_levels < 1) throw std::invalid_argument("AMG: sweeps and max_levels must be >= 1");
    return s;
}

}  // namespace

void define_linalg(py::module_& m) {
    using Matrix = PartitionedMatrix<double>;
    m.attr("block_kernels") = detail::kBlockKernels;  // "avx2" or "scalar" (linalg/block_kernels.hpp)
    py::class_<Matrix>(m, "PartitionedMatrix",
                       "Symmetric 3x3-block matrix split by domains: per part Aloc (upper triangle) and Aext.")
        .def_static("from_dense",
                    [](const Eigen::MatrixXd& dense, const std::vector<std::array<Index, 2>>& pairs, Index num_parts) {
                        const Index n = static_cast<Index>(dense.rows() / 3);
                        if (dense.rows() != dense.cols() || dense.rows() != 3 * n)
                            throw std::invalid_argument("from_dense: need a square 3n x 3n matrix");
                        auto dd = std::make_shared<DomainDecomposition>(n, pairs, num_parts);
                        Matrix A(std::make_shared<PartitionedPattern>(dd, pairs));
                        A.set_from_dense_user_order(dense);
                        return A;
                    },
                    py::arg("dense"), py::arg("pairs"), py::arg("num_parts"),
                    "Partition the graph of `pairs` and copy the (user-order) dense matrix's blocks.")
        .def_property_readonly("num_rows", &Matrix::num_rows)
        .def_property_readonly("num_parts", [](const Matrix& A) { return A.pattern().num_parts(); })
        .def_property_readonly("num_blocks", [](const Matrix& A) { return A.pattern().num_blocks(); })
        .def("to_dense", &Matrix::to_dense, "Dense full matrix in solver order.")
        .def("multiply", [](const Matrix& A, const VecX& x, int threads, bool single_precision) {
                 if (x.size() != 3 * A.num_rows()) throw std::invalid_argument("multiply: x must have 3 * num_rows entries");
                 VecX y(x.size());
                 py::gil_scoped_release release;
                 auto run = [&](const auto& M) {
                     parallel_for(M.pattern().num_parts(), Parallelism{threads}, [&](Index p0, Index p1) {
                         for (Index p = p0; p < p1; ++p) M.multiply_part(p, x, y);
                     }, 1);
                 };
                 if (single_precision) run(PartitionedMatrix<float>(A));
                 else run(A);
                 return y;
             }, py::arg("x"), py::arg("threads") = 1, py::arg("single_precision") = false,
             "y = A x with the partitioned symmetric kernel (single_precision: on the float32 copy of A's blocks).")
        .def("part_range", [](const Matrix& A, Index p) {
                 if (p < 0 || p >= A.pattern().num_parts()) throw py::index_error("part_range: no part " + std::to_string(p));
                 const auto& dd = A.pattern().decomposition();
                 return py::make_tuple(dd.part_begin(p), dd.part_end(p), dd.num_interior(p));
             }, py::arg("part"), "(begin, end, num_interior) of a part, solver order.")
        .def("blocks_of_row", [](const Matrix& A, Index i) {
                 if (i < 0 || i >= A.num_rows()) throw py::index_error("blocks_of_row: no row " + std::to_string(i));
                 const auto& P = A.pattern();
                 std::vector<Index> loc(P.cols().begin() + P.loc_begin(i), P.cols().begin() + P.loc_end(i));
                 std::vector<Index> ext(P.cols().begin() + P.loc_end(i), P.cols().begin() + P.ext_end(i));
                 return py::make_tuple(loc, ext);
             }, py::arg("row"), "Columns of row i's Aloc blocks (diagonal first) and Aext blocks.")
        .def_property_readonly("old_of_new", [](const Matrix& A) { return A.pattern().decomposition().old_of_new(); });

    m.def("ssor_apply",
          [](const Matrix& A, const VecX& r, const std::vector<bool>& free_mask, const std::string& preconditioner,
             double omega, bool single_precision, int threads) {
              if (r.size() != 3 * A.num_rows() || Index(free_mask.size()) != A.num_rows())
                  throw std::invalid_argument("ssor_apply: r needs 3 * num_rows entries and free_mask num_rows");
              const std::vector<char> mask(free_mask.begin(), free_mask.end());
              const PreconditionerKind kind = preconditioner_from_name(preconditioner);
              VecX z;
              auto run = [&](const auto& M_A) {
                  using Real = typename std::decay_t<decltype(M_A)>::Block::Scalar;
                  SsorSplitting<Real> M(kind, omega);
                  py::gil_scoped_release release;
                  setup_preconditioner(M, M_A, Parallelism{threads});
                  apply_ssor_inverse(M, M_A, r, z, mask, Parallelism{threads});
              };
              if (single_precision) run(PartitionedMatrix<float>(A));
              else run(A);
              return z;
          },
          py::arg("A"), py::arg("r"), py::arg("free_mask"), py::arg("preconditioner") = "ssor", py::arg("omega") = 1.0,
          py::arg("single_precision") = false, py::arg("threads") = 1,
          "z = M^-1 r for an SSOR-family preconditioner (ssor, global_ssor, block_jacobi), solver order (tests).");
    m.def("time_matrix_kernels",
          [](const Matrix& A, int threads, bool single_precision, int repeats) {
              if (threads < 1 || repeats < 1) throw std::invalid_argument("time_matrix_kernels: threads and repeats must be >= 1");
              KernelTimes t;
              {
                  py::gil_scoped_release release;
                  t = single_precision ? time_matrix_kernels(PartitionedMatrix<float>(A), Parallelism{threads}, repeats)
                                       : time_matrix_kernels(A, Parallelism{threads}, repeats);
              }
              py::dict d;
              d["spmv"] = t.spmv;
              d["aext"] = t.aext;
              d["ssor_sweeps"] = t.ssor_sweeps;
              return d;
          },
          py::arg("A"), py::arg("threads") = 1, py::arg("single_precision") = true, py::arg("repeats") = 10,
          "Best-of-repeats seconds of the SpMV, the Aext product and the SSOR sweep pair on A (benchmarks).");
    m.def("pcg",
          [](const Matrix& A, const VecX& b, const VecX& x0, const std::vector<bool>& free_mask,
             const std::string& preconditioner, double omega, bool single_precision, double tolerance,
             int max_iterations, int threads, const std::optional<CouplingArrays>& coupling_arrays) {
              if (b.size() != 3 * A.num_rows() || x0.size() != b.size() || Index(free_mask.size()) != A.num_rows())
                  throw std::invalid_argument("pcg: b and x0 need 3 * num_rows entries and free_mask num_rows");
              const std::vector<char> mask(free_mask.begin(), free_mask.end());
              const PreconditionerKind kind = preconditioner_from_name(preconditioner);
              const auto couplings = couplings_from(coupling_arrays, A.num_rows());
              if (single_precision)
                  return run_pcg(PartitionedMatrix<float>(A), b, x0, mask, kind, omega, tolerance, max_iterations, threads,
                                 couplings.get());
              return run_pcg(A, b, x0, mask, kind, omega, tolerance, max_iterations, threads, couplings.get());
          },
          py::arg("A"), py::arg("b"), py::arg("x0"), py::arg("free_mask"), py::arg("preconditioner") = "ssor",
          py::arg("omega") = 1.0, py::arg("single_precision") = false, py::arg("tolerance") = 1e-8,
          py::arg("max_iterations") = 10000, py::arg("threads") = 1, py::arg("couplings") = std::nullopt,
          "Partitioned PCG with constraint filtering, on A plus `couplings` (rows, weights, normals, coefficients, "
          "lumped: the cloth-cloth springs' four-vertex terms, solver order) if given; returns (x, iterations, "
          "relative residual, converged).");
    py::class_<PyAmg>(m, "AmgPreconditioner",
                      "Smoothed-aggregation AMG V-cycle of the constraint-filtered matrix (tests, benchmarks).")
        .def(py::init([](const Matrix& A, const std::vector<bool>& free_mask, const MatX3& positions,
                         bool single_precision, double strength_threshold, int max_levels, Index coarse_dofs,
                         int sweeps, int threads, const std::string& smoother, int chebyshev_degree,
                         bool filtered_smoothing, bool filtered_operator, int cycle_index, double prolongator_weight,
                         bool rotations, double filter_threshold) {
                 return new PyAmg(A, free_mask, positions, single_precision,
                                  amg_settings(strength_threshold, max_levels, coarse_dofs, sweeps, smoother,
                                               chebyshev_degree, filtered_smoothing, filtered_operator, cycle_index,
                                               prolongator_weight, rotations, filter_threshold),
                                  threads);
             }),
             py::arg("A"), py::arg("free_mask"), py::arg("positions"), py::arg("single_precision") = false,
             py::arg("strength_threshold") = AmgSettings{}.strength_threshold,
             py::arg("max_levels") = AmgSettings{}.max_levels, py::arg("coarse_dofs") = AmgSettings{}.coarse_dofs,
             py::arg("sweeps") = AmgSettings{}.sweeps, py::arg("threads") = 1, py::arg("smoother") = "gauss_seidel",
             py::arg("chebyshev_degree") = AmgSettings{}.chebyshev_degree,
             py::arg("filtered_smoothing") = AmgSettings{}.filtered_smoothing,
             py::arg("filtered_operator") = AmgSettings{}.filtered_operator,
             py::arg("cycle_index") = AmgSettings{}.cycle_index,
             py::arg("prolongator_weight") = AmgSettings{}.prolongator_weight,
             py::arg("rotations") = AmgSettings{}.rotations,
             py::arg("filter_threshold") = AmgSettings{}.filter_threshold,
             "Setup (aggregates, patterns, values) for A, its free mask and vertex positions (user order, n x 3); "
             "filtered_smoothing: smooth the prolongator with the strong couplings only (weak ones lumped); "
             "filtered_operator: build the hierarchy on the fine matrix with its weak couplings lumped onto the diagonal; "
             "cycle_index: 1 V-cycle, 2 W-cycle; prolongator_weight: omega * rho(D^-1 A); rotations: rigid rotations "
             "in the near-nullspace (else translations only).")
        .def("refresh", &PyAmg::refresh, py::arg("A"), py::arg("threads") = 1, py::arg("reuse_spectral_radius") = false,
             "New values (prolongators, coarse operators, smoothers) for a matrix of the same pattern; "
             "reuse_spectral_radius keeps each level's rho(D^-1 A) from the last refresh.")
        .def("refresh_fine", &PyAmg::refresh_fine, py::arg("A"), py::arg("threads") = 1,
             "New values on the fine level only (operator, smoother); coarse levels kept from the last refresh.")
        .def("apply", &PyAmg::apply, py::arg("r"), py::arg("threads") = 1, "z = S M^-1 S r (solver order).")
        .def("solve", &PyAmg::solve, py::arg("b"), py::arg("x0"), py::arg("tolerance") = 1e-8,
             py::arg("max_iterations") = 1000, py::arg("threads") = 1, py::arg("float_operator") = false,
             py::arg("A") = nullptr, py::arg("couplings") = std::nullopt,
             "AMG-preconditioned CG on the setup's matrix (in float storage if float_operator), or on A (same "
             "pattern) with this possibly stale hierarchy, plus `couplings` (rows, weights, normals, coefficients, "
             "lumped: the cloth-cloth springs' four-vertex terms, solver order) in the operator: (x, iterations, "
             "relative residual, converged).")
        .def_property_readonly("setup_seconds", &PyAmg::setup_seconds, "Seconds of the last setup or refresh.")
        .def_property_readonly("num_levels", [](const PyAmg& h) {
            return h.inspect([](const auto&, const auto& M) { return M.num_levels(); });
        })
        .def("level_rows", [](const PyAmg& h, int l) {
            return h.inspect([&](const auto&, const auto& M) { return M.level_matrix(check_level(M, l)).num_rows; });
        }, py::arg("level"), "Block rows (3 dofs each) of level l; a coarse node is two block rows.")
        .def("level_blocks", [](const PyAmg& h, int l) {
            return h.inspect([&](const auto&, const auto& M) { return M.level_matrix(check_level(M, l)).num_blocks(); });
        }, py::arg("level"), "Stored 3x3 blocks of level l (both triangles).")
        .def("level_part_begin", [](const PyAmg& h, int l) {
            return h.inspect([&](const auto&, const auto& M) { return M.level_matrix(check_level(M, l)).part_begin; });
        }, py::arg("level"), "Block-row ranges of the parts on level l.")
        .def("level_dense", [](const PyAmg& h, int l) {
            return h.inspect([&](const auto&, const auto& M) { return M.level_matrix(check_level(M, l)).to_dense(); });
        }, py::arg("level"), "Dense operator of level l (level 0: the filtered matrix, solver order).")
        .def("aggregates", [](const PyAmg& h, int l) {
            return h.inspect([&](const auto&, const auto& M) {
                return M.aggregation(check_level(M, l, true)).aggregate_of_node;
            });
        }, py::arg("level"), "Aggregate of each node of level l (-1: constrained).")
        .def("aggregate_part_begin", [](const PyAmg& h, int l) {
            return h.inspect([&](const auto&, const auto& M) { return M.aggregation(check_level(M, l, true)).part_begin; });
        }, py::arg("level"), "Aggregates of part p: [begin[p], begin[p+1]).")
        .def("near_nullspace", [](const PyAmg& h, int l) {
            return h.inspect([&](const auto&, const auto& M) { return M.near_nullspace(check_level(M, l)); });
        }, py::arg("level"), "Near-nullspace B of level l (3 rows x 6).")
        .def("tentative_prolongator", [](const PyAmg& h, int l) {
            return h.inspect([&](const auto&, const auto& M) {
                return Eigen::MatrixXd(M.tentative_prolongator(check_level(M, l, true)));
            });
        }, py::arg("level"), "Dense tentative prolongator from level l + 1 to level l (small tests).")
        .def("prolongator", [](const PyAmg& h, int l) {
            return h.inspect([&](const auto&, const auto& M) { return Eigen::MatrixXd(M.prolongator(check_level(M, l, true))); });
        }, py::arg("level"), "Dense smoothed prolongator from level l + 1 to level l (small tests).")
        .def("omega", [](const PyAmg& h, int l) {
            return h.inspect([&](const auto&, const auto& M) { return M.omega(check_level(M, l, true)); });
        }, py::arg("level"), "Prolongator smoothing weight 4 / (3 rho(D^-1 A)) of level l.");

    m.def("amg_pcg",
          [](const Matrix& A, const VecX& b, const VecX& x0, const std::vector<bool>& free_mask, const MatX3& positions,
             double tolerance, int max_iterations, bool single_precision, int threads, double strength_threshold,
             int max_levels, Index coarse_dofs, int sweeps, bool float_operator, const std::string& smoother,
             int chebyshev_degree) {
              if (b.size() != 3 * A.num_rows() || x0.size() != b.size() || Index(free_mask.size()) != A.num_rows())
                  throw std::invalid_argument("amg_pcg: b and x0 need 3 * num_rows entries and free_mask num_rows");
              PyAmg amg(A, free_mask, positions, single_precision,
                        amg_settings(strength_threshold, max_levels, coarse_dofs, sweeps, smoother, chebyshev_degree), threads);
              return amg.solve(b, x0, tolerance, max_iterations, threads, float_operator);
          },
          py::arg("A"), py::arg("b"), py::arg("x0"), py::arg("free_mask"), py::arg("positions"),
          py::arg("tolerance") = 1e-8, py::arg("max_iterations") = 1000, py::arg("single_precision") = false,
          py::arg("threads") = 1, py::arg("strength_threshold") = AmgSettings{}.strength_threshold,
          py::arg("max_levels") = AmgSettings{}.max_levels, py::arg("coarse_dofs") = AmgSettings{}.coarse_dofs,
          py::arg("sweeps") = AmgSettings{}.sweeps, py::arg("float_operator") = false,
          py::arg("smoother") = "gauss_seidel", py::arg("chebyshev_degree") = AmgSettings{}.chebyshev_degree,
          "PCG preconditioned by the smoothed-aggregation AMG V-cycle, with constraint filtering; "
          "single_precision stores every level of the hierarchy in float32, float_operator also CG's matrix. "
          "Returns (x, iterations, relative residual, converged).");
    m.def("invert_spd_block",
          [](const Mat3& block) {
              Mat3 inverse;
              if (!invert_spd_block(block, inverse))
                  throw std::invalid_argument("invert_spd_block: the block is not symmetric positive definite");
              return inverse;
          },
          py::arg("block"), "Inverse of an SPD 3x3 block, as the preconditioners compute it (tests).");
    m.def("solve_direct",
          [](const Matrix& A, const VecX& b, const VecX& x_constrained, const std::vector<bool>& free_mask) {
              const std::vector<char> mask(free_mask.begin(), free_mask.end());
              return solve_direct(A, b, x_constrained, mask);
          },
          py::arg("A"), py::arg("b"), py::arg("x_constrained"), py::arg("free_mask"),
          "Reference solve with Eigen's SimplicialLDLT of the same filtered system.");
}

}  // namespace muslin::bindings
