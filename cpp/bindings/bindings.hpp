#pragma once
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <limits>
#include <string>

#include "muslin/common/types.hpp"

namespace muslin::bindings {

namespace py = pybind11;

/// An #F x 3 index array from any integer numpy array.  pybind11's Eigen cast to int32 would wrap
/// indices beyond 2^31 (and truncate floats) silently; this refuses them, naming `what`.
inline MatX3i index_rows(const py::handle& value, const char* what) {
    const py::array a = py::array::ensure(value);
    if (!a) throw py::type_error(std::string(what) + " must be an integer array of shape (m, 3)");
    const char kind = a.dtype().kind();
    if (a.size() > 0 && kind != 'i' && kind != 'u')
        throw py::type_error(std::string(what) + " must be an integer array of shape (m, 3); got dtype " +
                             std::string(py::str(a.dtype())));
    if (a.ndim() != 2 || a.shape(1) != 3) throw py::value_error(std::string(what) + " must have shape (m, 3)");
    const auto wide = py::array_t<long long, py::array::c_style | py::array::forcecast>::ensure(a);
    const auto rows = static_cast<Index>(a.shape(0));
    MatX3i out(rows, 3);
    const long long* data = wide.data();
    for (Index f = 0; f < rows; ++f)
        for (int k = 0; k < 3; ++k) {
            const long long v = data[3 * static_cast<size_t>(f) + k];
            if (v < std::numeric_limits<Index>::min() || v > std::numeric_limits<Index>::max())
                throw py::value_error(std::string(what) + ": triangle " + std::to_string(f) + " has index " +
                                      std::to_string(v) + ", beyond the 32-bit range");
            out(f, k) = static_cast<Index>(v);
        }
    return out;
}

void define_material(py::module_& m);
void define_linalg(py::module_& m);
void define_simulator(py::module_& m);
void define_collision(py::module_& m);

}  // namespace muslin::bindings
