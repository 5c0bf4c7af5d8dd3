"""Human-readable summaries of a finished simulation run (examples and scripts)."""
from __future__ import annotations

#: Phases listed by :func:`phase_summary`, as keys of ``Simulator.stats()`` (``total_<phase>``).
SUMMARY_PHASES = ("forces", "assembly", "pc_setup", "solve", "coll_handling", "coll_refit", "coll_traversal",
                  "coll_response")


def phase_summary(sim, setup_seconds: float, bake_seconds: float, frames: int) -> str:
    """Wall time per frame, engine time per step and per phase, contacts and CG iterations of `sim`
    (a :class:`muslin.Simulator`) after `frames` frames baked in `bake_seconds`."""
    s = sim.stats()
    steps, step = max(1, sim.step_count), s["total_seconds"]
    lines = [f"setup {setup_seconds:.2f} s, bake {bake_seconds:.2f} s = {1e3 * bake_seconds / max(1, frames):.1f} "
             f"ms/frame ({1e3 * step / steps:.2f} ms/step engine)"]
    for phase in SUMMARY_PHASES:
        seconds = s["total_" + phase]
        lines.append(f"  {phase:<15} {seconds:8.3f} s  {seconds / step if step else 0.0:6.1%} of step time")
    lines.append(f"  contacts {s['total_contacts'] / steps:.0f} per step, CCD impacts {s['total_ccd_impacts']}, "
                 f"fail-safe projected {s['total_failsafe_projected']} frozen {s['total_failsafe_frozen']}, "
                 f"CG iterations {s['total_cg_iterations'] / steps:.1f} per step")
    return "\n".join(lines)
