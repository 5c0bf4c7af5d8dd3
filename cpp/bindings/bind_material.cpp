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

/// None -> `none` (the engine's "not set": the simulator's value applies).
double or_none(const py::object& value, double none) { return value.is_none() ? none : value.cast<double>(); }

}  // namespace

void define_material(py::module_& m) {
    py::class_<Material>(m, "Material",
                         "Thin-sheet material in SI units: isotropic (E, nu), or orthotropic when "
                         "warp_stiffness_n_m > 0 (warp / weft / shear E*h, G*h in N/m; poisson_ratio is nu12).")
        .def(py::init([](double density_kg_m2, double thickness_m, double youngs_modulus_pa, double poisson_ratio,
                         double bending_stiffness_n_m, double damping_s, const py::object& bending_stiffness_nm,
                         double warp_stiffness_n_m, double weft_stiffness_n_m, double shear_stiffness_n_m,
                         const py::object& strain_limit, const py::object& drag_normal_n_s_m3,
                         const py::object& drag_tangential_n_s_m3) {
                 if (!bending_stiffness_nm.is_none()) {
                     warn_renamed("bending_stiffness_nm");
                     bending_stiffness_n_m = bending_stiffness_nm.cast<double>();
                 }
                 Material mat{density_kg_m2, thickness_m, youngs_modulus_pa, poisson_ratio, bending_stiffness_n_m, damping_s};
                 mat.warp_stiffness_n_m = warp_stiffness_n_m;
                 mat.weft_stiffness_n_m = weft_stiffness_n_m;
                 mat.shear_stiffness_n_m = shear_stiffness_n_m;
                 mat.strain_limit = or_none(strain_limit, -1.0);
                 mat.drag_normal_n_s_m3 = or_none(drag_normal_n_s_m3, -1.0);
                 mat.drag_tangential_n_s_m3 = or_none(drag_tangential_n_s_m3, -1.0);
                 mat.validate();
                 return mat;
             }),
             py::arg("density_kg_m2") = Material{}.density_kg_m2, py::arg("thickness_m") = Material{}.thickness_m,
             py::arg("youngs_modulus_pa") = Material{}.youngs_modulus_pa, py::arg("poisson_ratio") = Material{}.poisson_ratio,
             py::arg("bending_stiffness_n_m") = Material{}.bending_stiffness_n_m, py::arg("damping_s") = Material{}.damping_s,
             py::kw_only(), py::arg("bending_stiffness_nm") = py::none(), py::arg("warp_stiffness_n_m") = 0.0,
             py::arg("weft_stiffness_n_m") = 0.0, py::arg("shear_stiffness_n_m") = 0.0,
             py::arg("strain_limit") = py::none(), py::arg("drag_normal_n_s_m3") = py::none(),
             py::arg("drag_tangential_n_s_m3") = py::none(),
             "bending_stiffness_n_m: B per unit width in N*m (N*m^2/m). bending_stiffness_nm: its deprecated former "
             "name (it read as nanometres), same units; warns. warp/weft/shear_stiffness_n_m: an orthotropic "
             "membrane (all three > 0; E1*h, E2*h, G12*h in N/m; the warp follows the cloth's warp_direction or "
             "uv); 0: isotropic from E and nu. strain_limit: largest edge stretch kept per step (0.03: 3%; 0: off; "
             "None: the simulator's). drag_normal_n_s_m3 / drag_tangential_n_s_m3: air drag along the surface "
             "normal and in its plane (both or neither; None: the simulator's isotropic air_drag).")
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
        .def_readwrite("warp_stiffness_n_m", &Material::warp_stiffness_n_m, "E1*h along the warp, N/m; 0: isotropic")
        .def_readwrite("weft_stiffness_n_m", &Material::weft_stiffness_n_m, "E2*h along the weft, N/m")
        .def_readwrite("shear_stiffness_n_m", &Material::shear_stiffness_n_m, "G12*h in-plane shear, N/m")
        .def_property(
            "strain_limit", [](const Material& mat) -> py::object {
                return mat.strain_limit < 0.0 ? py::object(py::none()) : py::object(py::float_(mat.strain_limit));
            },
            [](Material& mat, const py::object& v) { mat.strain_limit = or_none(v, -1.0); },
            "largest edge stretch (length - rest) / rest kept after each step; 0: off; None: the simulator's")
        .def_property(
            "drag_normal_n_s_m3", [](const Material& mat) -> py::object {
                return mat.has_own_drag() ? py::object(py::float_(mat.drag_normal_n_s_m3)) : py::object(py::none());
            },
            [](Material& mat, const py::object& v) { mat.drag_normal_n_s_m3 = or_none(v, -1.0); },
            "air drag along the surface normal, N*s/m^3; None: the simulator's air_drag")
        .def_property(
            "drag_tangential_n_s_m3", [](const Material& mat) -> py::object {
                return mat.drag_tangential_n_s_m3 >= 0.0 ? py::object(py::float_(mat.drag_tangential_n_s_m3))
                                                         : py::object(py::none());
            },
            [](Material& mat, const py::object& v) { mat.drag_tangential_n_s_m3 = or_none(v, -1.0); },
            "air drag in the surface's plane, N*s/m^3; None: the simulator's air_drag")
        .def_property_readonly("orthotropic", &Material::orthotropic)
        .def_property_readonly("plane_stress_n_m", &Material::plane_stress_n_m,
                               "(Q11, Q12, Q22, G) in N/m, material frame (first axis: warp)")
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
                   ", damping_s=" + std::to_string(mat.damping_s) +
                   (mat.orthotropic() ? ", warp_stiffness_n_m=" + std::to_string(mat.warp_stiffness_n_m) +
                                            ", weft_stiffness_n_m=" + std::to_string(mat.weft_stiffness_n_m) +
                                            ", shear_stiffness_n_m=" + std::to_string(mat.shear_stiffness_n_m)
                                      : std::string()) +
                   (mat.strain_limit >= 0.0 ? ", strain_limit=" + std::to_string(mat.strain_limit) : std::string()) +
                   (mat.has_own_drag() ? ", drag_normal_n_s_m3=" + std::to_string(mat.drag_normal_n_s_m3) +
                                             ", drag_tangential_n_s_m3=" + std::to_string(mat.drag_tangential_n_s_m3)
                                       : std::string()) +
                   ")";
        });
}

}  // namespace muslin::bindings
