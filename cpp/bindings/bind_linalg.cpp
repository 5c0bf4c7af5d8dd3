#include "bindings.hpp"
#include "muslin/linalg/block_jacobi.hpp"
#include "muslin/linalg/block_sym_matrix.hpp"
#include "muslin/linalg/direct_solve.hpp"
#include "muslin/linalg/pcg.hpp"

namespace muslin::bindings {

void define_linalg(py::module_& m) {
    using Matrix = BlockSymMatrix<double>;
    py::class_<Matrix>(m, "BlockSymMatrix", "Symmetric 3x3-block matrix, upper-triangle block CRS storage.")
        .def_property_readonly("num_rows", &Matrix::num_rows)
        .def_property_readonly("num_blocks", [](const Matrix& A) { return A.pattern().num_blocks(); })
        .def("to_dense", &Matrix::to_dense)
        .def("multiply", [](const Matrix& A, const VecX& x, int threads) {
            VecX y;
            A.multiply(x, y, Parallelism{threads});
            return y;
        }, py::arg("x"), py::arg("threads") = 1);

    m.def("pcg_block_jacobi",
          [](const Matrix& A, const VecX& b, VecX x, const std::vector<bool>& free_mask, double tolerance,
             int max_iterations, int threads) {
              std::vector<char> mask(free_mask.begin(), free_mask.end());
              Parallelism par{threads};
              BlockJacobi M;
              M.setup(A, par);
              PcgTimers timers;
              py::gil_scoped_release release;
              const PcgResult r = pcg(A, M, b, x, mask, PcgSettings{tolerance, max_iterations}, par, timers);
              py::gil_scoped_acquire acquire;
              return py::make_tuple(x, r.iterations, r.relative_residual, r.converged);
          },
          py::arg("A"), py::arg("b"), py::arg("x0"), py::arg("free_mask"), py::arg("tolerance") = 1e-8,
          py::arg("max_iterations") = 10000, py::arg("threads") = 1,
          "Block-Jacobi PCG with constraint filtering; returns (x, iterations, relative residual, converged).");
    m.def("solve_direct",
          [](const Matrix& A, const VecX& b, const VecX& x_constrained, const std::vector<bool>& free_mask) {
              std::vector<char> mask(free_mask.begin(), free_mask.end());
              return solve_direct(A, b, x_constrained, mask);
          },
          py::arg("A"), py::arg("b"), py::arg("x_constrained"), py::arg("free_mask"),
          "Reference solve with Eigen's SimplicialLDLT of the same filtered system.");
}

}  // namespace muslin::bindings
