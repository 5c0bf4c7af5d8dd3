import os
import shutil
from pathlib import Path

import numpy as np
import pytest


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


_SNAPSHOT_SUFFIXES = {".pc2", ".obj", ".npz", ".abc", ".json"}


@pytest.fixture(autouse=True)
def _snapshot_written_caches(request):
    """With MUSLIN_SNAPSHOT_DIR set, copy every cache a test wrote under tmp_path into
    $MUSLIN_SNAPSHOT_DIR/<module>__<test>/, so that a refactoring can be checked byte for byte
    against the caches written before it (docs/ARCHITECTURE.md)."""
    target_root = os.environ.get("MUSLIN_SNAPSHOT_DIR")
    # Taken before the test so that tmp_path is torn down after this fixture, not before.
    tmp_path = request.getfixturevalue("tmp_path") if target_root and "tmp_path" in request.fixturenames else None
    yield
    if tmp_path is None:
        return
    target = Path(target_root) / f"{Path(request.node.fspath).stem}__{request.node.name}"
    for path in sorted(tmp_path.rglob("*")):
        if path.is_file() and path.suffix in _SNAPSHOT_SUFFIXES:
            destination = target / path.relative_to(tmp_path)
            destination.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, destination)
