"""Fixtures for the Blender add-on tests.

bpy writes into the user's Blender profile unless BLENDER_USER_RESOURCES points elsewhere, so it is
set to a throw-away folder here, before any test module imports bpy.
"""

from __future__ import annotations

import atexit
import importlib.util
import os
import shutil
import sys
import tempfile
from pathlib import Path

import pytest

ADDON_DIR = Path(__file__).resolve().parents[2] / "addon" / "muslin" / "blender"
ADDON_MODULE = "muslin_blender_addon"  # the package name the add-on is loaded under in tests

if "bpy" not in sys.modules:
    _user_resources = tempfile.mkdtemp(prefix="muslin-blender-user-")
    os.environ["BLENDER_USER_RESOURCES"] = _user_resources
    atexit.register(shutil.rmtree, _user_resources, ignore_errors=True)


def load_addon():
    """Import addon/muslin/blender as the package ``ADDON_MODULE`` (relative imports work as in Blender)."""
    if ADDON_MODULE in sys.modules:
        return sys.modules[ADDON_MODULE]
    spec = importlib.util.spec_from_file_location(
        ADDON_MODULE, ADDON_DIR / "__init__.py", submodule_search_locations=[str(ADDON_DIR)]
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules[ADDON_MODULE] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def addon():
    """The add-on package, registered for the whole session."""
    pytest.importorskip("bpy")
    module = load_addon()
    module.register()
    yield module
    module.unregister()


@pytest.fixture(autouse=True)
def _reset_blender(tmp_path, monkeypatch):
    """An empty factory scene before each test (a no-op where bpy was never imported).

    The system temp folder, where bakes of unsaved files go, is the test's own tmp_path.
    """
    bpy = sys.modules.get("bpy")
    if bpy is not None:
        bpy.ops.wm.read_factory_settings(use_empty=True)
        monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    yield
