"""Muslin's benchmarks, one module per `muslin bench TARGET`: :mod:`.solver`, :mod:`.collisions` and
:mod:`.blender` (its Blender side, which needs bpy, is :mod:`muslin.blender.bench`); :mod:`.common`
holds what they share. Measured results are in docs/benchmarks.md."""
