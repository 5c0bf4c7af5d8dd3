#include "bindings.hpp"
#include "muslin/sim/simulator.hpp"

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

py::dict stats_dict(const StepStats& s) {
    py::dict d;
    d["forces"] = s.forces;
    d["assembly"] = s.assembly;
    d["pc_setup"] = s.pc_setup;
    d["pc_apply"] = s.pc_apply;
    d["spmv"] = s.spmv;
    d["vector_ops"] = s.vector_ops;
    d["solve"] = s.solve;
    d["step"] = s.step;
    d["cg_iterations"] = s.cg_iterations;
    d["cg_residual"] = s.cg_residual;
    d["cg_converged"] = s.cg_converged;
    d["coll_handling"] = s.coll_handling;
    d["coll_refit"] = s.coll_refit;
    d["coll_traversal"] = s.coll_traversal;
    d["coll_response"] = s.coll_response;
    d["contacts"] = s.contacts;
    d["ccd_impacts"] = s.ccd_impacts;
    d["failsafe_projected"] = s.failsafe_projected;
    d["failsafe_frozen"] = s.failsafe_frozen;
    d["self_contacts"] = s.self_contacts;
    d["self_impacts"] = s.self_impacts;
    d["impact_zones"] = s.impact_zones;
    d["self_frozen"] = s.self_frozen;
    d["bv_tests"] = s.bv_tests;
    d["leaf_tests"] = s.leaf_tests;
    d["traversal_tasks"] = s.traversal_tasks;
    d["estimated_work"] = s.estimated_work;
    d["estimated_actual_work"] = s.estimated_actual_work;
    d["work_estimate_error"] = s.work_estimate_error();
    return d;
}

}  // namespace

void define_simulator(py::module_& m) {
    py::register_exception<SimulationError>(m, "SimulationError", PyExc_RuntimeError);

    py::class_<ClothDesc>(m, "ClothDesc", "One cloth: rest positions (#V x 3), triangles (#F x 3), material, pins.")
        .def(py::init([](MatX3 rest, MatX3i triangles, Material material, std::vector<Index> pinned, std::string name,
                         double friction) {
                 return ClothDesc{std::move(rest), std::move(triangles), material, std::move(pinned), std::move(name),
                                  friction};
             }),
             py::arg("rest"), py::arg("triangles"), py::arg("material"), py::arg("pinned"), py::arg("name") = "cloth",
             py::arg("friction") = -1.0)
        .def_readonly("rest", &ClothDesc::rest)
        .def_readonly("triangles", &ClothDesc::triangles)
        .def_readonly("material", &ClothDesc::material)
        .def_readonly("friction", &ClothDesc::friction)
        .def_readonly("pinned", &ClothDesc::pinned)
        .def_readonly("name", &ClothDesc::name);

    py::class_<ColliderDesc>(m, "ColliderDesc", "One static or kinematic collider: vertices (#V x 3), triangles (#F x 3).")
        .def(py::init([](MatX3 vertices, MatX3i triangles, double thickness_m, double friction, std::string name) {
                 ColliderDesc d{std::move(vertices), std::move(triangles), thickness_m, friction, std::move(name)};
                 d.validate(0);
                 return d;
             }),
             py::arg("vertices"), py::arg("triangles"), py::arg("thickness_m") = ColliderDesc{}.thickness_m,
             py::arg("friction") = ColliderDesc{}.friction, py::arg("name") = "collider")
        .def_readonly("vertices", &ColliderDesc::vertices)
        .def_readonly("triangles", &ColliderDesc::triangles)
        .def_readonly("thickness_m", &ColliderDesc::thickness_m)
        .def_readonly("friction", &ColliderDesc::friction)
        .def_readonly("name", &ColliderDesc::name);

    py::class_<SimulatorParams>(m, "SimulatorParams")
        .def(py::init([](double dt, int substeps, Vec3 gravity, int threads, double air_drag, double cg_tolerance,
                         int cg_max_iterations, int partitions, const std::string& preconditioner, double ssor_omega,
                         const std::string& precision, double contact_stiffness, double contact_stick_damping,
                         double ccd_thickness_fraction, int impulse_iterations, bool self_collision,
                         double self_thickness_m, int self_impulse_iterations, int self_zone_iterations,
                         const std::string& collision_strategy) {
                 SimulatorParams p;
                 p.collision.traversal.strategy = split_strategy_from_name(collision_strategy);
                 p.self_collision.traversal.strategy = p.collision.traversal.strategy;
                 p.self_collision.enabled = self_collision;
                 p.self_collision.thickness_m = self_thickness_m;
                 p.self_collision.impulse_iterations = self_impulse_iterations;
                 p.self_collision.zone_iterations = self_zone_iterations;
                 p.collision.penalty_stiffness = contact_stiffness;
                 p.collision.stick_damping = contact_stick_damping;
                 p.collision.ccd_thickness_fraction = ccd_thickness_fraction;
                 p.collision.impulse_iterations = impulse_iterations;
                 p.dt = dt;
                 p.substeps = substeps;
                 p.gravity = gravity;
                 p.threads = threads;
                 p.air_drag = air_drag;
                 p.cg.tolerance = cg_tolerance;
                 p.cg.max_iterations = cg_max_iterations;
                 p.partitions = partitions;
                 p.preconditioner = preconditioner_from_name(preconditioner);
                 p.ssor_omega = ssor_omega;
                 if (precision != "float32" && precision != "float64")
                     throw std::invalid_argument("precision must be 'float32' or 'float64'; got '" + precision + "'");
                 p.single_precision = precision == "float32";
                 p.validate();
                 return p;
             }),
             py::arg("dt") = SimulatorParams{}.dt, py::arg("substeps") = SimulatorParams{}.substeps,
             py::arg("gravity") = SimulatorParams{}.gravity, py::arg("threads") = SimulatorParams{}.threads,
             py::arg("air_drag") = SimulatorParams{}.air_drag, py::arg("cg_tolerance") = SimulatorParams{}.cg.tolerance,
             py::arg("cg_max_iterations") = SimulatorParams{}.cg.max_iterations,
             py::arg("partitions") = SimulatorParams{}.partitions,
             py::arg("preconditioner") = preconditioner_name(SimulatorParams{}.preconditioner),
             py::arg("ssor_omega") = SimulatorParams{}.ssor_omega, py::arg("precision") = "float32",
             py::arg("contact_stiffness") = CollisionSettings{}.penalty_stiffness,
             py::arg("contact_stick_damping") = CollisionSettings{}.stick_damping,
             py::arg("ccd_thickness_fraction") = CollisionSettings{}.ccd_thickness_fraction,
             py::arg("impulse_iterations") = CollisionSettings{}.impulse_iterations,
             py::arg("self_collision") = SelfCollisionSettings{}.enabled,
             py::arg("self_thickness_m") = SelfCollisionSettings{}.thickness_m,
             py::arg("self_impulse_iterations") = SelfCollisionSettings{}.impulse_iterations,
             py::arg("self_zone_iterations") = SelfCollisionSettings{}.zone_iterations,
             py::arg("collision_strategy") = split_strategy_name(TraversalSettings{}.strategy))
        .def_readonly("dt", &SimulatorParams::dt)
        .def_readonly("substeps", &SimulatorParams::substeps)
        .def_readonly("gravity", &SimulatorParams::gravity)
        .def_readonly("threads", &SimulatorParams::threads)
        .def_readonly("air_drag", &SimulatorParams::air_drag)
        .def_property_readonly("cg_tolerance", [](const SimulatorParams& p) { return p.cg.tolerance; })
        .def_property_readonly("cg_max_iterations", [](const SimulatorParams& p) { return p.cg.max_iterations; })
        .def_readonly("partitions", &SimulatorParams::partitions)
        .def_property_readonly("preconditioner", [](const SimulatorParams& p) { return preconditioner_name(p.preconditioner); })
        .def_readonly("ssor_omega", &SimulatorParams::ssor_omega)
        .def_property_readonly("contact_stiffness", [](const SimulatorParams& p) { return p.collision.penalty_stiffness; })
        .def_property_readonly("contact_stick_damping", [](const SimulatorParams& p) { return p.collision.stick_damping; })
        .def_property_readonly("ccd_thickness_fraction", [](const SimulatorParams& p) { return p.collision.ccd_thickness_fraction; })
        .def_property_readonly("impulse_iterations", [](const SimulatorParams& p) { return p.collision.impulse_iterations; })
        .def_property_readonly("self_collision", [](const SimulatorParams& p) { return p.self_collision.enabled; })
        .def_property_readonly("self_thickness_m", [](const SimulatorParams& p) { return p.self_collision.thickness_m; })
        .def_property_readonly("collision_strategy", [](const SimulatorParams& p) { return split_strategy_name(p.collision.traversal.strategy); })
        .def_property_readonly("precision", [](const SimulatorParams& p) { return p.single_precision ? "float32" : "float64"; });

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
        .def("set_state", [](Simulator& s, const MatX3& x, const MatX3& v) {
                 if (x.rows() != s.positions().rows() || v.rows() != s.velocities().rows())
                     throw std::invalid_argument("set_state: positions and velocities must be #V x 3 for the whole scene");
                 s.positions_mutable() = x;
                 s.velocities_mutable() = v;
             }, py::arg("positions"), py::arg("velocities"))
        .def("state", [](const Simulator& s) {
                 const SimulatorState st = s.state();
                 py::dict d;
                 d["positions"] = st.positions;
                 d["velocities"] = st.velocities;
                 d["warm_start"] = st.warm_start;
                 d["step_count"] = st.step_count;
                 d["frame_count"] = st.frame_count;
                 d["collider_positions"] = st.collider_positions;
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
                 } catch (const py::error_already_set&) {
                     throw std::invalid_argument("restore_state: not a Simulator.state() dict (missing key)");
                 } catch (const py::cast_error&) {
                     throw std::invalid_argument("restore_state: a value of the state has the wrong type or shape");
                 }
                 s.set_state(st);
             }, py::arg("state"))
        .def("pin_positions", &Simulator::pin_positions)
        .def("set_threads", &Simulator::set_threads, py::arg("threads"))
        .def_property_readonly("params", &Simulator::params)
        .def_property_readonly("num_cloths", [](const Simulator& s) { return s.model().num_cloths(); })
        .def("num_vertices", [](const Simulator& s, Index c) { return s.model().num_cloth_vertices(c); }, py::arg("cloth") = 0)
        .def("num_pins", [](const Simulator& s, Index c) { return s.model().num_pins_of(c); }, py::arg("cloth") = 0)
        .def("pin_offset", [](const Simulator& s, Index c) { return s.model().pin_offset(c); }, py::arg("cloth") = 0)
        .def_property_readonly("total_vertices", [](const Simulator& s) { return s.model().num_vertices(); })
        .def_property_readonly("total_pins", [](const Simulator& s) { return s.model().pinned().size(); })
        .def_property_readonly("vertex_mass", [](const Simulator& s) { return s.model().vertex_mass(); })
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
