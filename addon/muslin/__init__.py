"""Muslin: a fast multi-core cloth engine (implicit co-rotated FEM, Thomaszewski et al. 2007).

Scripting API: :class:`Cloth`, :class:`Material`, :class:`Simulator` (see ``docs/API.md``).
"""
import os as _os

# Idle OpenMP threads sleep instead of spinning, unless the user chose otherwise.  libgomp's default
# spins ~300,000 times at every barrier; with any other load on the machine (Blender's own threads,
# a second bake on a farm node) a spinning thread holds the core its partner needs, and the
# partitioned PCG (3 barriers per iteration) went from 0.8 s to 9-25 s per frame of the dress
# scene at 2 threads on a loaded 2-core machine, against 0.7-0.8 s with passive waiting.  Read
# when libgomp loads, so it has to be set before the engine is imported; a process that loaded
# libgomp earlier keeps its own policy.  Set OMP_WAIT_POLICY=ACTIVE on a dedicated machine.
if "OMP_WAIT_POLICY" not in _os.environ and "GOMP_SPINCOUNT" not in _os.environ:
    _os.environ["OMP_WAIT_POLICY"] = "PASSIVE"

from ._engine import Material, SimulationError  # noqa: E402
from .simulation import Cloth, Collider, Simulator, material_presets  # noqa: E402

__version__ = "0.1.0"
__all__ = ["Cloth", "Collider", "Material", "SimulationError", "Simulator", "material_presets", "__version__"]
