#include "muslin/sim/integrator.hpp"

#include <stdexcept>

namespace muslin {

Integrator integrator_from_name(const std::string& name) {
    if (name == "implicit_euler") return Integrator::implicit_euler;
    if (name == "bdf2") return Integrator::bdf2;
    throw std::invalid_argument("unknown integrator '" + name + "': choose 'implicit_euler' or 'bdf2'");
}

std::string integrator_name(Integrator kind) { return kind == Integrator::bdf2 ? "bdf2" : "implicit_euler"; }

double system_step(Integrator kind, double h) { return kind == Integrator::bdf2 ? 2.0 * h / 3.0 : h; }

}  // namespace muslin
