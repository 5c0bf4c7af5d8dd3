#include "bindings.hpp"

#include "muslin/common/parallel.hpp"
#include "muslin/common/stream_triad.hpp"

namespace muslin::bindings { void define_untangle(py::module_& m); }  // bind_untangle.cpp

PYBIND11_MODULE(_engine, m) {
    m.doc() = "Muslin cloth engine (C++). Use the `muslin` package rather than this module directly.";
    namespace mb = muslin::bindings;
    mb::define_material(m);
    mb::define_linalg(m);
    mb::define_simulator(m);
    mb::define_collision(m);
    mb::define_untangle(m);
    m.def("hardware_threads", &muslin::hardware_threads, "Number of processors OpenMP sees.");
    m.def("serial_after_fork", &muslin::serial_after_fork,
          "True in a child forked after the parent ran threads: the engine then runs on one thread.");
    m.def("stream_triad_gbps", [](muslin::Index n, int repeats, int threads) {
              if (n < 1 || repeats < 1 || threads < 1)
                  throw pybind11::value_error("stream_triad_gbps: n, repeats and threads must be at least 1");
              pybind11::gil_scoped_release release;
              return muslin::stream_triad_gbps(n, repeats, muslin::Parallelism{threads});
          }, pybind11::arg("n"), pybind11::arg("repeats") = 10, pybind11::arg("threads") = 1,
          "STREAM triad bandwidth (GB/s) over n doubles per array, best of `repeats`.");
}
