"""Muslin: a fast multi-core cloth engine (implicit co-rotated FEM, Thomaszewski et al. 2007).

Scripting API: :class:`Cloth`, :class:`Material`, :class:`Simulator` (see ``docs/API.md``).
"""
import os as _os

# Waiting OpenMP threads spin briefly, then sleep, unless the user chose otherwise: libgomp's long
# default spin holds cores that other load (Blender's threads, a second bake) needs, and the solver
# waits at 3 barriers per CG iteration (measurements: docs/benchmarks.md). It is read when libgomp
# loads, so it is set before the engine is imported; a process that loaded libgomp earlier keeps its own.
if "OMP_WAIT_POLICY" not in _os.environ and "GOMP_SPINCOUNT" not in _os.environ:
    _os.environ["GOMP_SPINCOUNT"] = "3000"

from ._engine import ConcurrentUseError, Material, SimulationError  # noqa: E402
from .simulation import Cloth, Collider, Simulator, material_presets  # noqa: E402
from .untangle import UntangleError, UntangleResult, untangle, untangle_scene  # noqa: E402
from . import seams  # noqa: E402  (muslin.seams: seam checks and welding, used by Cloth(seams=))

__version__ = "0.1.0"
__all__ = ["Cloth", "Collider", "ConcurrentUseError", "Material", "SimulationError", "Simulator", "UntangleError", "UntangleResult",
           "material_presets", "untangle", "untangle_scene", "__version__"]
