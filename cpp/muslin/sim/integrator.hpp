#pragma once
#include <string>

#include "muslin/common/types.hpp"

namespace muslin {

/// The time integrator of the linearized implicit step (one linear solve per step either way).
///
/// * implicit_euler: backward Euler, linearized (Baraff & Witkin 1998; paper sec. 3.1).  First
///   order; its numerical damping grows with the step (docs/benchmarks.md, "Large steps").
/// * bdf2: the second-order backward differentiation formula, linearized as in Hauth & Etzmuss
///   (2001) and Choi & Ko (2002): x1 = x0 + (x0 - x_1)/3 + (2h/3) v1 and
///   M (v1 - v0 - (v0 - v_1)/3) = (2h/3) f(x1, v1).  Its step matrix is implicit Euler's at the
///   step 2h/3; the history enters the right-hand side (Bdf2History).
enum class Integrator { implicit_euler, bdf2 };

Integrator integrator_from_name(const std::string& name);
std::string integrator_name(Integrator kind);

/// The step the implicit system is assembled with: h for implicit Euler, 2h/3 for BDF2.
double system_step(Integrator kind, double h);

/// What BDF2 carries from the previous step, per vertex (model order): that step's start position,
/// velocity and elastic force.  Empty before the first step (Simulator::start_bdf2_history); a
/// vertex whose motion a constraint stage (strain limit, collision response) changed restarts from
/// constant velocity (Simulator::advance_bdf2_history).
struct Bdf2History {
    MatX3 positions, velocities, forces;
    bool empty() const { return positions.rows() == 0; }
    void clear() { positions.resize(0, 3), velocities.resize(0, 3), forces.resize(0, 3); }
};

}  // namespace muslin
