#include "bindings.hpp"
#include "muslin/model/material.hpp"

namespace muslin::bindings {

void define_material(py::module_& m) {
    py::class_<Material>(m, "Material", "Isotropic thin-sheet material in SI units.")
        .def(py::init([](double density_kg_m2, double thickness_m, double youngs_modulus_pa, double poisson_ratio,
                         double bending_stiffness_nm, double damping_s) {
                 Material mat{density_kg_m2, thickness_m, youngs_modulus_pa, poisson_ratio, bending_stiffness_nm, damping_s};
                 mat.validate();
                 return mat;
             }),
             py::arg("density_kg_m2") = Material{}.density_kg_m2, py::arg("thickness_m") = Material{}.thickness_m,
             py::arg("youngs_modulus_pa") = Material{}.youngs_modulus_pa, py::arg("poisson_ratio") = Material{}.poisson_ratio,
             py::arg("bending_stiffness_nm") = Material{}.bending_stiffness_nm, py::arg("damping_s") = Material{}.damping_s)
        .def_readwrite("density_kg_m2", &Material::density_kg_m2)
        .def_readwrite("thickness_m", &Material::thickness_m)
        .def_readwrite("youngs_modulus_pa", &Material::youngs_modulus_pa)
        .def_readwrite("poisson_ratio", &Material::poisson_ratio)
        .def_readwrite("bending_stiffness_nm", &Material::bending_stiffness_nm)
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
                   ", bending_stiffness_nm=" + std::to_string(mat.bending_stiffness_nm) +
                   ", damping_s=" + std::to_string(mat.damping_s) + ")";
        });
}

}  // namespace muslin::bindings
