"""Muslin cloth for Blender: a Physics panel that bakes a mesh with the Muslin engine.

Blender 4.2+ extension (see blender_manifest.toml). The engine is the ``muslin`` Python package,
bundled as a wheel under ./wheels/ by tools/build_extension.py, or installed in Blender's Python.
Only properties, operators and panels load at registration; the engine is imported when a bake runs.
"""

from . import handlers, operators, panels, properties

_modules = (properties, operators, panels, handlers)


def register() -> None:
    for module in _modules:
        module.register()


def unregister() -> None:
    for module in reversed(_modules):
        module.unregister()
