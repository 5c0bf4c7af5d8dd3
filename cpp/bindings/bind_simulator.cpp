#include "bindings.hpp"
#include "muslin/sim/simulator.hpp"

#include <type_traits>
#include <utility>

namespace muslin::bindings {

namespace {

using RowMajorX3 = py::array_t<double, py::array::c_style>;

/// Read-only numpy view of rows [begin, begin + count) of an #V x 3 array owned by `owner`.
py::array rows_view(const MatX3& m, Index begin, Index count, py::handle owner) {
    py::array view(py::dtype::of<double>(), {static_cast<py::ssize_t>(count), py::ssize_t(3)},
                   {static_cast<py::ssize_t>(3 * sizeof(double)), static_cast<py::ssize_t>(sizeof(double))},
                   m.data() + 3 * static_cast<size_t>(begin), owner);
    view.attr("setflags")(py::arg("write") = false);
    return view;
}

std::string enum_name(PreconditionerKind kind) { return preconditioner_name(kind); }
std::string enum_name(SplitStrategy strategy) { return split_strategy_name(strategy); }
PreconditionerKind enum_from_name(const std::string& name, PreconditionerKind) { return preconditioner_from_name(name); }
SplitStrategy enum_from_name(const std::string& name, SplitStrategy) { return split_strategy_from_name(name); }
std::string enum_name(Integrator kind) { return integrator_name(kind); }
Integrator enum_from_name(const std::string& name, Integrator) { return integrator_from_name(name); }

/// A settings struct as a Python class with one read-write attribute per entry of its field table
/// (enums by name, nested settings as nested objects), default-constructible with the engine's
/// defaults.
template <class T>
py::class_<T> bind_settings(py::module_& m, const char* name, const char* doc) {
    py::class_<T> cls(m, name, doc);
    cls.def(py::init<>());
    T::for_each_field([&](const char* field, auto member, const char* field_doc) {
        using M = std::remove_reference_t<decltype(std::declval<T&>().*member)>;
        if constexpr (std::is_enum_v<M>) {
            cls.def_property(
                field, [member](const T& t) { return enum_name(t.*member); },
                [member](T& t, const std::string& value) { t.*member = enum_from_name(value, M{}); }, field_doc);
        } else {
            cls.def_readwrite(field, member, field_doc);
        }
    });
    return cls;
}

template <class Stats>
void add_stats(py::dict& d, const Stats& s) {
    Stats::for_each_field([&](const char* name, auto member, Combine, const char*) { d[name] = s.*member; });
}

template <class Stats>
void add_stat_fields(py::list& out) {
    Stats::for_each_field([&](const char* name, auto, Combine how, const char*) {
        out.append(py::make_tuple(name, how == Combine::sum ? "sum" : how == Combine::all ? "all" : "last"));
    });
}

py::dict stats_dict(const StepStats& s) {
    py::dict d;
    add_stats(d, s);
    add_stats(d, s.collision);
    d["work_estimate_error"] = s.work_estimate_error();
    return d;
}

}  // namespace

void define_simulator(py::module_& m) {
    py::register_exception<SimulationError>(m, "SimulationError", PyExc_RuntimeError);
    py::register_exception<ConcurrentUseError>(m, "ConcurrentUseError", PyExc_RuntimeError);

    py::class_<ClothDesc>(m, "ClothDesc",
                          "One cloth: rest shape (#V x 3), triangles (#F x 3), material, pins, and optional initial "
                          "positions (#V x 3; None: start at the rest shape).")
        .def(py::init([](MatX3 rest, const py::object& triangles, Material material, std::vector<Index> pinned,
                         std::string name, double friction, std::optional<MatX3> positions,
                         std::vector<double> pin_weights, double pin_stiffness_n_m, std::optional<VecX> membrane_scale,
                         std::optional<VecX> bending_scale, std::optional<VecX> mass_scale,
                         std::optional<VecX> rest_length_scale, std::optional<std::vector<Index>> colliders,
                         double pressure_pa, bool self_collision,
                         double self_contact_distance_m, std::vector<std::array<Index, 2>> seam_pairs,
                         double seam_stiffness_n_m, std::optional<MatX3> triangle_rest, bool flat_bending_rest,
                         std::optional<MatX3> warp_direction, std::optional<MatX2> uv) {
                 ClothDesc d{std::move(rest), index_rows(triangles, "triangles"), material, std::move(pinned),
                             std::move(name), friction, positions ? std::move(*positions) : MatX3()};
                 d.pin_weights = std::move(pin_weights);
                 d.pin_stiffness_n_m = pin_stiffness_n_m;
                 d.membrane_scale = membrane_scale.value_or(VecX());
                 d.bending_scale = bending_scale.value_or(VecX());
                 d.mass_scale = mass_scale.value_or(VecX());
                 d.rest_length_scale = rest_length_scale.value_or(VecX());
                 d.collides_with_all = !colliders.has_value();
                 d.colliders = colliders.value_or(std::vector<Index>{});
                 d.pressure_pa = pressure_pa;
                 d.self_collision = self_collision;
                 d.self_contact_distance_m = self_contact_distance_m;
                 d.seam_pairs = std::move(seam_pairs);
                 d.seam_stiffness_n_m = seam_stiffness_n_m;
                 d.triangle_rest = triangle_rest.value_or(MatX3());
                 d.flat_bending_rest = flat_bending_rest;
                 d.warp_direction = warp_direction.value_or(MatX3());
                 d.uv = uv.value_or(MatX2());
                 return d;
             }),
             py::arg("rest"), py::arg("triangles"), py::arg("material"), py::arg("pinned"), py::arg("name") = "cloth",
             py::arg("friction") = -1.0, py::arg("positions") = py::none(), py::kw_only(),
             py::arg("pin_weights") = std::vector<double>{}, py::arg("pin_stiffness_n_m") = ClothDesc{}.pin_stiffness_n_m,
             py::arg("membrane_scale") = py::none(), py::arg("bending_scale") = py::none(),
             py::arg("mass_scale") = py::none(), py::arg("rest_length_scale") = py::none(),
             py::arg("colliders") = py::none(), py::arg("pressure_pa") = 0.0, py::arg("self_collision") = true,
             py::arg("self_contact_distance_m") = -1.0,
             py::arg("seam_pairs") = std::vector<std::array<Index, 2>>{},
             py::arg("seam_stiffness_n_m") = ClothDesc{}.seam_stiffness_n_m, py::arg("triangle_rest") = py::none(),
             py::arg("flat_bending_rest") = false, py::arg("warp_direction") = py::none(), py::arg("uv") = py::none())
        .def_readonly("rest", &ClothDesc::rest)
        .def_readonly("positions", &ClothDesc::positions)
        .def_readonly("triangles", &ClothDesc::triangles)
        .def_readonly("material", &ClothDesc::material)
        .def_readonly("friction", &ClothDesc::friction)
        .def_readonly("pinned", &ClothDesc::pinned)
        .def_readonly("name", &ClothDesc::name)
        .def_readonly("pin_weights", &ClothDesc::pin_weights)
        .def_readonly("pin_stiffness_n_m", &ClothDesc::pin_stiffness_n_m)
        .def_readonly("seam_pairs", &ClothDesc::seam_pairs)
        .def_readonly("seam_stiffness_n_m", &ClothDesc::seam_stiffness_n_m);

    py::class_<ColliderDesc>(m, "ColliderDesc",
                             "One static or kinematic collider: vertices (#V x 3), triangles (#F x 3). The simulator "
                             "validates it, naming its index in the scene.")
        .def(py::init<>(), "The engine's defaults (no geometry).")
        .def(py::init([](MatX3 vertices, const py::object& triangles, double contact_distance_m, double friction,
                         std::string name, bool one_sided) {
                 return ColliderDesc{std::move(vertices), index_rows(triangles, "collider triangles"), contact_distance_m,
                                     friction, std::move(name), one_sided};
             }),
             py::arg("vertices"), py::arg("triangles"), py::arg("contact_distance_m") = ColliderDesc{}.contact_distance_m,
             py::arg("friction") = ColliderDesc{}.friction, py::arg("name") = ColliderDesc{}.name,
             py::arg("one_sided") = ColliderDesc{}.one_sided)
        .def_readonly("vertices", &ColliderDesc::vertices)
        .def_readonly("triangles", &ColliderDesc::triangles)
        .def_readonly("contact_distance_m", &ColliderDesc::contact_distance_m)
        .def_readonly("friction", &ColliderDesc::friction)
        .def_readonly("name", &ColliderDesc::name)
        .def_readonly("one_sided", &ColliderDesc::one_sided);

    bind_settings<TraversalSettings>(m, "TraversalSettings", "BVH traversal controls (paper sec. 5); change only the time.");
    bind_settings<PcgSettings>(m, "PcgSettings", "Linear solver controls.");
    bind_settings<CollisionSettings>(m, "CollisionSettings", "Cloth-vs-collider response controls.")
        .def("validate", &CollisionSettings::validate);
    bind_settings<SelfCollisionSettings>(m, "SelfCollisionSettings", "Cloth-cloth response controls.")
        .def("validate", &SelfCollisionSettings::validate);
    bind_settings<SimulatorParams>(m, "SimulatorParams",
                                   "Simulator settings; a default-constructed one holds the engine's defaults.")
        .def("validate", &SimulatorParams::validate);
    m.def("step_stats_fields", [] {
        py::list out;
        add_stat_fields<StepStats>(out);
        add_stat_fields<CollisionStats>(out);
        return out;
    }, "(name, how totals combine: 'sum', 'all' or 'last') of every step statistic, in dict order.");

    py::class_<Simulator>(m, "Simulator")
        .def(py::init<const std::vector<ClothDesc>&, const SimulatorParams&, const std::vector<ColliderDesc>&>(),
             py::arg("cloths"), py::arg("params"), py::arg("colliders") = std::vector<ColliderDesc>{},
             py::call_guard<py::gil_scoped_release>())
        .def_property_readonly("num_colliders", &Simulator::num_colliders)
        .def("set_collider_positions", &Simulator::set_collider_positions, py::arg("index"), py::arg("positions"),
             "Collider `index`'s positions at the end of the next frame (interpolated across its substeps).")
        .def("collider_positions", [](const Simulator& s, Index i) { return s.collider(i).x1(); }, py::arg("index"))
        .def("step", [](Simulator& s, std::optional<MatX3> targets) {
                 py::gil_scoped_release release;
                 s.step(targets ? &*targets : nullptr);
             }, py::arg("pin_targets") = py::none())
        .def("advance_frame", [](Simulator& s, std::optional<MatX3> targets) {
                 py::gil_scoped_release release;
                 s.advance_frame(targets ? &*targets : nullptr);
             }, py::arg("pin_targets") = py::none())
        .def("positions", [](py::object self, Index cloth) {
                 const Simulator& s = self.cast<const Simulator&>();
                 return rows_view(s.positions(), s.model().offset(cloth), s.model().num_cloth_vertices(cloth), self);
             }, py::arg("cloth") = 0)
        .def("velocities", [](py::object self, Index cloth) {
                 const Simulator& s = self.cast<const Simulator&>();
                 return rows_view(s.velocities(), s.model().offset(cloth), s.model().num_cloth_vertices(cloth), self);
             }, py::arg("cloth") = 0)
        .def("overwrite_positions_velocities_for_tests", [](Simulator& s, const MatX3& x, const MatX3& v) {
                 if (x.rows() != s.positions().rows() || v.rows() != s.velocities().rows())
                     throw std::invalid_argument("overwrite_positions_velocities_for_tests: positions and velocities "
                                                 "must be #V x 3 for the whole scene");
                 s.positions_mutable() = x;
                 s.velocities_mutable() = v;
                 s.forget_integrator_history();
             }, py::arg("positions"), py::arg("velocities"),
             "Tests only: replaces positions and velocities, unchecked for finiteness, leaving the warm start, "
             "counts and colliders as they are (restore_state restores a whole state).")
        .def("state", [](const Simulator& s) {
                 const SimulatorState st = s.state();
                 py::dict d;
                 d["positions"] = st.positions;
                 d["velocities"] = st.velocities;
                 d["warm_start"] = st.warm_start;
                 d["step_count"] = st.step_count;
                 d["frame_count"] = st.frame_count;
                 d["collider_positions"] = st.collider_positions;
                 d["scene_hash"] = st.scene_hash;
                 d["pin_targets"] = st.pin_targets;
                 if (!st.bdf2_history.empty()) {
                     d["bdf2_positions"] = st.bdf2_history.positions;
                     d["bdf2_velocities"] = st.bdf2_history.velocities;
                     d["bdf2_forces"] = st.bdf2_history.forces;
                 }
                 return d;
             }, "Everything carried between frames, as a dict of arrays (see SimulatorState).")
        .def("restore_state", [](Simulator& s, const py::dict& d) {
                 SimulatorState st;
                 try {
                     st.positions = d["positions"].cast<MatX3>();
                     st.velocities = d["velocities"].cast<MatX3>();
                     st.warm_start = d["warm_start"].cast<VecX>();
                     st.step_count = d["step_count"].cast<long>();
                     st.frame_count = d["frame_count"].cast<long>();
                     st.collider_positions = d["collider_positions"].cast<std::vector<MatX3>>();
                     st.scene_hash = d["scene_hash"].cast<std::uint64_t>();
                     // Optional: states saved before soft pins have none (soft pins then aim where they are).
                     if (d.contains("pin_targets")) st.pin_targets = d["pin_targets"].cast<MatX3>();
                     // Optional: BDF2's history (absent with implicit Euler; without it BDF2 restarts).
                     if (d.contains("bdf2_positions")) {
                         st.bdf2_history.positions = d["bdf2_positions"].cast<MatX3>();
                         st.bdf2_history.velocities = d["bdf2_velocities"].cast<MatX3>();
                         st.bdf2_history.forces = d["bdf2_forces"].cast<MatX3>();
                     }
                 } catch (const py::error_already_set&) {
                     throw std::invalid_argument("restore_state: not a Simulator.state() dict (missing key)");
                 } catch (const py::cast_error&) {
                     throw std::invalid_argument("restore_state: a value of the state has the wrong type or shape");
                 }
                 s.restore_state(st);
             }, py::arg("state"))
        .def("set_wind", &Simulator::set_wind, py::arg("wind"),
             "#V x 3 air velocity (m/s) per vertex, model order (0 rows: still air); drag acts on v - wind.")
        .def("pin_positions", &Simulator::pin_positions, "#pins x 3: where the pinned vertices are.")
        .def("pin_targets", &Simulator::pin_targets,
             "#pins x 3: each pin's current target (an exact pin's position; a soft pin's last target).")
        .def("pin_weights", [](const Simulator& s, Index c) {
                 const auto& w = s.model().pin_weights();
                 const Index begin = s.model().pin_offset(c);
                 return std::vector<double>(w.begin() + begin, w.begin() + begin + s.model().num_pins_of(c));
             }, py::arg("cloth") = 0, "Weights of one cloth's pins (1: exact, below 1: soft, 0: free).")
        .def("set_threads", &Simulator::set_threads, py::arg("threads"))
        .def_property_readonly("params", &Simulator::params)
        .def_property_readonly("num_cloths", [](const Simulator& s) { return s.model().num_cloths(); })
        .def("num_vertices", [](const Simulator& s, Index c) { return s.model().num_cloth_vertices(c); }, py::arg("cloth") = 0)
        .def("num_pins", [](const Simulator& s, Index c) { return s.model().num_pins_of(c); }, py::arg("cloth") = 0)
        .def("pin_offset", [](const Simulator& s, Index c) { return s.model().pin_offset(c); }, py::arg("cloth") = 0)
        .def_property_readonly("total_vertices", [](const Simulator& s) { return s.model().num_vertices(); })
        .def_property_readonly("total_pins", [](const Simulator& s) { return s.model().pinned().size(); })
        .def_property_readonly("vertex_mass", [](const Simulator& s) { return s.model().vertex_mass(); })
        .def("vertex_masses", [](const Simulator& s, Index c) {
                 return VecX(s.model().vertex_mass().segment(s.model().offset(c), s.model().num_cloth_vertices(c)));
             }, py::arg("cloth") = 0, "Lumped vertex masses of one cloth (kg), its vertex order.")
        .def_property_readonly("step_count", &Simulator::step_count)
        .def_property_readonly("frame_count", &Simulator::frame_count)
        .def_property_readonly("time", &Simulator::time)
        .def("kinetic_energy", &Simulator::kinetic_energy)
        .def("last_stats", [](const Simulator& s) { return stats_dict(s.last_stats()); })
        .def("total_stats", [](const Simulator& s) { return stats_dict(s.total_stats()); })
        .def("elastic_forces", &Simulator::elastic_forces, py::arg("x"))
        .def("elastic_energy", &Simulator::elastic_energy, py::arg("x"))
        .def("stiffness", &Simulator::stiffness_dense, py::arg("x"), "Dense stiffness in user order.")
        .def("system", [](Simulator& s) {
                 PartitionedMatrix<double> A;
                 VecX b;
                 std::vector<char> mask;
                 s.system(A, b, mask);
                 return py::make_tuple(std::move(A), std::move(b), std::vector<bool>(mask.begin(), mask.end()));
             }, "(A, b, free_mask) of the next step's linear system, solver order, double precision.")
        .def_property_readonly("num_partitions", [](const Simulator& s) { return s.decomposition().num_parts(); })
        .def_property_readonly("edge_cut", [](const Simulator& s) { return s.decomposition().edge_cut(); })
        .def_property_readonly("matrix_blocks", &Simulator::matrix_blocks,
                               "Stored 3x3 blocks of the system matrix (Aloc upper triangles + Aext).");
}

}  // namespace muslin::bindings
