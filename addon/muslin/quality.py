"""Quality levels: named trade-offs between speed and accuracy for :class:`muslin.Simulator`.

A level sets the time step, the linear solver's tolerance and the collision passes; any of those
given explicitly to the simulator wins over its level. "default" is what ``Simulator()`` runs
with. The step sizes come from the substep studies in docs/benchmarks.md ("Large steps"): at 1/72 s
(3 substeps of a 24 fps frame) the paper dress, the paper ribbon and a sheet dropped on the
mannequin keep zero intersecting pairs at every frame, yarn strain within the strain limit as at
1/240 s, and cloth resting on colliders and on cloth at rest; 1/48 s (2 substeps) strains the
dress's yarns beyond the limit at landing, so it is only "draft". The tolerances come from the
study in docs/benchmarks.md ("CG tolerance 1e-4 by default"): 1e-4 keeps the same gates and stays
as close to a tight solve as the step's own error allows, at 25-35% fewer CG iterations than 1e-5.
"""

from __future__ import annotations

import dataclasses
import math

__all__ = ["QualityLevel", "QUALITY_LEVELS", "DEFAULT_QUALITY", "FRAME_RATE", "resolve_step"]

#: The frame rate a level's substeps are counted at when neither dt nor substeps is given.
FRAME_RATE = 24.0


@dataclasses.dataclass(frozen=True)
class QualityLevel:
    """step_s: seconds per substep; cg_tolerance: CG's relative true-residual tolerance;
    impulse_iterations: CCD passes of stopping impulses (cloth-collider and cloth-cloth) before
    the fail-safes."""

    step_s: float
    cg_tolerance: float
    impulse_iterations: int

    @property
    def substeps_per_frame(self) -> int:
        """Substeps of a 1/FRAME_RATE s frame."""
        return self.substeps_for(1.0 / FRAME_RATE)

    def substeps_for(self, frame_s: float) -> int:
        """Substeps of a frame of frame_s seconds at (about) this level's step."""
        return steps_in(frame_s, self.step_s)


def steps_in(frame_s: float, step_s: float) -> int:
    """Whole steps of about step_s seconds in a frame of frame_s seconds (at least 1)."""
    return max(1, round(frame_s / step_s))


QUALITY_LEVELS: dict[str, QualityLevel] = {
    "draft": QualityLevel(step_s=1.0 / 48.0, cg_tolerance=1e-3, impulse_iterations=2),
    "default": QualityLevel(step_s=1.0 / 72.0, cg_tolerance=1e-4, impulse_iterations=4),
    "high": QualityLevel(step_s=1.0 / 240.0, cg_tolerance=1e-6, impulse_iterations=8),
}
DEFAULT_QUALITY = "default"


def level(name: str) -> QualityLevel:
    """The level called ``name``; a ValueError listing the levels otherwise."""
    if not isinstance(name, str) or name not in QUALITY_LEVELS:
        raise ValueError(f"quality must be one of {', '.join(repr(k) for k in QUALITY_LEVELS)}; got {name!r}")
    return QUALITY_LEVELS[name]


def resolve_step(quality: QualityLevel, dt: float | None, substeps: int | None) -> tuple[float, int]:
    """(dt, substeps) from what the user gave: both are kept as given; with one, the other is chosen
    so that a frame lasts 1/FRAME_RATE s (substeps rounded, at least 1); with neither, the level's."""
    if dt is None and substeps is None:
        return quality.step_s, quality.substeps_per_frame
    if dt is None:  # a bad substeps is reported by the simulator's own check
        usable = isinstance(substeps, (int, float)) and not isinstance(substeps, bool) and substeps >= 1
        return (1.0 / (FRAME_RATE * substeps) if usable else quality.step_s), substeps
    if substeps is None:  # likewise a bad dt
        usable = isinstance(dt, (int, float)) and not isinstance(dt, bool) and math.isfinite(dt) and dt > 0
        return dt, steps_in(1.0 / FRAME_RATE, dt) if usable else 1
    return dt, substeps
