#include "bindings.hpp"
#include "muslin/linalg/block_inverse.hpp"
#include "muslin/linalg/direct_solve.hpp"
#include "muslin/linalg/pcg.hpp"

namespace muslin::bindings {

namespace {

template <typename Real>
py::tuple run_pcg(const PartitionedMatrix<Real>& A, const VecX& b, VecX x, const std::vector<char>& mask,
                  PreconditionerKind kind, double omega, double tolerance, int max_iterations, int threads) {
    const Parallelism par{threads};
    SsorSplitting<Real> M(kind, omega);
    PcgTimers timers;
    PcgResult r;
    {
        py::gil_scoped_release release;
        setup_preconditioner(M, A, par);
        r = pcg(A, M, b, x, mask, PcgSettings{tolerance, max_iterations}, par, timers);
    }
    return py::make_tuple(x, r.iterations, r.relative_residual, r.converged);
}

}  // namespace

void define_linalg(py::module_& m) {
    using Matrix = PartitionedMatrix<double>;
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
        .def("multiply", [](const Matrix& A, const VecX& x, int threads) {
                 if (x.size() != 3 * A.num_rows()) throw std::invalid_argument("multiply: x must have 3 * num_rows entries");
                 VecX y(x.size());
                 py::gil_scoped_release release;
                 parallel_for(A.pattern().num_parts(), Parallelism{threads}, [&](Index p0, Index p1) {
                     for (Index p = p0; p < p1; ++p) A.multiply_part(p, x, y);
                 }, 1);
                 return y;
             }, py::arg("x"), py::arg("threads") = 1, "y = A x with the partitioned symmetric kernel.")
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

    m.def("pcg",
          [](const Matrix& A, const VecX& b, const VecX& x0, const std::vector<bool>& free_mask,
             const std::string& preconditioner, double omega, bool single_precision, double tolerance,
             int max_iterations, int threads) {
              if (b.size() != 3 * A.num_rows() || x0.size() != b.size() || Index(free_mask.size()) != A.num_rows())
                  throw std::invalid_argument("pcg: b and x0 need 3 * num_rows entries and free_mask num_rows");
              const std::vector<char> mask(free_mask.begin(), free_mask.end());
              const PreconditionerKind kind = preconditioner_from_name(preconditioner);
              if (single_precision)
                  return run_pcg(PartitionedMatrix<float>(A), b, x0, mask, kind, omega, tolerance, max_iterations, threads);
              return run_pcg(A, b, x0, mask, kind, omega, tolerance, max_iterations, threads);
          },
          py::arg("A"), py::arg("b"), py::arg("x0"), py::arg("free_mask"), py::arg("preconditioner") = "ssor",
          py::arg("omega") = 1.0, py::arg("single_precision") = false, py::arg("tolerance") = 1e-8,
          py::arg("max_iterations") = 10000, py::arg("threads") = 1,
          "Partitioned PCG with constraint filtering; returns (x, iterations, relative residual, converged).");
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
