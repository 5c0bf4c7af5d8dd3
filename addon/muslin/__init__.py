"""Muslin: a fast multi-core cloth engine (implicit co-rotated FEM, Thomaszewski et al. 2007).

Scripting API: :class:`Cloth`, :class:`Material`, :class:`Simulator` (see ``docs/API.md``).
"""
from ._engine import Material, SimulationError
from .simulation import Cloth, Collider, Simulator, material_presets

__version__ = "0.1.0"
__all__ = ["Cloth", "Collider", "Material", "SimulationError", "Simulator", "material_presets", "__version__"]
