#include "bindings.hpp"

#include "muslin/common/parallel.hpp"

PYBIND11_MODULE(_engine, m) {
    m.doc() = "Muslin cloth engine (C++). Use the `muslin` package rather than this module directly.";
    namespace mb = muslin::bindings;
    mb::define_material(m);
    mb::define_linalg(m);
    mb::define_simulator(m);
    mb::define_collision(m);
    m.def("hardware_threads", &muslin::hardware_threads, "Number of processors OpenMP sees.");
}
