#include "bindings.hpp"
#include "muslin/model/material.hpp"

namespace muslin::bindings {

namespace {

/// The former keyword read as nanometres; it keeps working (same N*m value) with a DeprecationWarning.
void warn_renamed(const char* old_name) {
    const std::string message = std::string("Material.") + old_name +
                                " is deprecated: use bending_stiffness_n_m (the same value, N*m per unit width)";
    if (PyErr_WarnEx(PyExc_DeprecationWarning, message.c_str(), 2) != 0) throw py::error_already_set();
}

}  // namespace

void define_material(py::module_& m) {
    py::class_<Material>(m, "Material", "Isotropic thin-sheet material in SI units.")
        .def(py::init([](double density_kg_m2, double thickness_m, double youngs_modulus_pa, double poisson_ratio,
                         double bending_stiffness_n_m, double damping_s, const py::object& bending_stiffness_nm) {
                 if (!bending_stiffness_nm.is_none()) {
                     warn_renamed("bending_stiffness_nm");
                     bending_stiffness_n_m = bending_stiffness_nm.cast<double>();
                 }
                 Material mat{density_kg_m2, thickness_m, youngs_modulus_pa, poisson_ratio, bending_stiffness_n_m, damping_s};
                 mat.validate();
                 return mat;
             }),
             py::arg("density_kg_m2") = Material{}.density_kg_m2, py::arg("thickness_m") = Material{}.thickness_m,
             py::arg("youngs_modulus_pa") = Material{}.youngs_modulus_pa, py::arg("poisson_ratio") = Material{}.poisson_ratio,
             py::arg("bending_stiffness_n_m") = Material{}.bending_stiffness_n_m, py::arg("damping_s") = Material{}.damping_s,
             py::kw_only(), py::arg("bending_stiffness_nm") = py::none(),
             "bending_stiffness_n_m: B per unit width in N*m (N*m^2/m). bending_stiffness_nm: its deprecated former "
             "name (it read as nanometres), same units; warns.")
        .def_readwrite("density_kg_m2", &Material::density_kg_m2)
        .def_readwrite("thickness_m", &Material::thickness_m)
        .def_readwrite("youngs_modulus_pa", &Material::youngs_modulus_pa)
        .def_readwrite("poisson_ratio", &Material::poisson_ratio)
        .def_readwrite("bending_stiffness_n_m", &Material::bending_stiffness_n_m, "B per unit width, N*m")
        .def_property(
            "bending_stiffness_nm",
            [](const Material& mat) {
                warn_renamed("bending_stiffness_nm");
                return mat.bending_stiffness_n_m;
            },
            [](Material& mat, double value) {
                warn_renamed("bending_stiffness_nm");
                mat.bending_stiffness_n_m = value;
            },
            "Deprecated: bending_stiffness_n_m (same value, N*m).")
        .def_readwrite("damping_s", &Material::damping_s)
        .def_property_readonly("lame_mu", &Material::lame_mu)
        .def_property_readonly("lame_lambda", &Material::lame_lambda)
        .def("validate", &Material::validate)
        .def_static("preset", &Material::preset, py::arg("name"))
        .def_static("preset_names", &Material::preset_names)
        .def("__repr__", [](const Material& mat) {
            return "Material(density_kg_m2=" + std::to_string(mat.density_kg_m2) +
                   ", thickness_m=" + std::to_string(mat.thickness_m) +
                   ", youngs_modulus_pa=" + std::to_string(mat.youngs_modulus_pa) +
                   ", poisson_ratio=" + std::to_string(mat.poisson_ratio) +
                   ", bending_stiffness_n_m=" + std::to_string(mat.bending_stiffness_n_m) +
                   ", damping_s=" + std::to_string(mat.damping_s) + ")";
        });
}

}  // namespace muslin::bindings
