"""Muslin: a fast multi-core cloth engine (implicit co-rotated FEM, Thomaszewski et al. 2007).

Scripting API: :class:`Cloth`, :class:`Material`, :class:`Simulator` (see ``docs/API.md``).
"""
import os as _os

# Waiting OpenMP threads spin briefly, then sleep, unless the user chose otherwise.  libgomp's
# default spins ~300,000 times at every barrier; with other load on the machine (Blender's own
# threads, a second bake on a farm node) a spinning thread holds the core its partner needs, and
# the partitioned PCG (3 barriers per iteration) went from 0.8 s to 9-25 s per frame of the dress
# scene at 2 threads.  Measured on the ribbon scene at 2 threads (ms per frame, idle machine /
# with two busy processes on the 2 cores): spin count 3,000: 442 / 1,208; 10,000: 435 / 2,049;
# 30,000: 428 / 3,657; passive (no spinning): 813-989 / 1,048; 1 thread: 816 / 1,137.  Read when
# libgomp loads, so it is set before the engine is imported; a process that loaded libgomp
# earlier keeps its own setting.
if "OMP_WAIT_POLICY" not in _os.environ and "GOMP_SPINCOUNT" not in _os.environ:
    _os.environ["GOMP_SPINCOUNT"] = "3000"

from ._engine import Material, SimulationError  # noqa: E402
from .simulation import Cloth, Collider, Simulator, material_presets  # noqa: E402

__version__ = "0.1.0"
__all__ = ["Cloth", "Collider", "Material", "SimulationError", "Simulator", "material_presets", "__version__"]
