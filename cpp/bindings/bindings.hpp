#pragma once
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

namespace muslin::bindings {

namespace py = pybind11;

void define_material(py::module_& m);
void define_linalg(py::module_& m);
void define_simulator(py::module_& m);
void define_collision(py::module_& m);

}  // namespace muslin::bindings
