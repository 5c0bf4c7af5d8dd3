"""Engine checkpoints beside a cache, so an interrupted bake resumes bit-identically.

A checkpoint is one ``.npz`` holding :meth:`muslin.Simulator.state` plus a small header (format
version, the frame it was taken after, and a fingerprint of the scene given by the caller, e.g.
vertex counts and a digest of the geometry, materials and settings).  The state itself carries the
engine's hash of the scene it was taken from, which ``restore_state`` checks.  It is written to a temporary file and renamed over the old one, so a crash while
writing leaves the previous checkpoint intact.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Mapping

import numpy as np

__all__ = ["FORMAT_VERSION", "CheckpointError", "save_checkpoint", "load_checkpoint", "checkpoint_path",
           "checkpoint_frame"]

FORMAT_VERSION = 2  # 2: the state carries the engine's scene_hash


class CheckpointError(ValueError):
    """A checkpoint that is missing, unreadable or from another scene."""


def checkpoint_path(cache_path: str | os.PathLike) -> Path:
    """Where the checkpoint of the cache at ``cache_path`` lives: ``<cache>.state.npz``."""
    return Path(os.fspath(cache_path) + ".state.npz")


#: The keys of Simulator.state() that carry BDF2's history (integrator="bdf2"; absent otherwise).
BDF2_HISTORY_KEYS = ("bdf2_positions", "bdf2_velocities", "bdf2_forces")


def save_checkpoint(path: str | os.PathLike, state: Mapping[str, Any], frame: int,
                    fingerprint: Mapping[str, Any] | None = None) -> None:
    """Writes ``state`` (from Simulator.state()) taken after scene frame ``frame`` to ``path`` atomically."""
    path = Path(path)
    colliders = list(state["collider_positions"])
    arrays = {
        "format_version": np.int64(FORMAT_VERSION),
        "frame": np.int64(frame),
        "positions": np.asarray(state["positions"], dtype=np.float64),
        "velocities": np.asarray(state["velocities"], dtype=np.float64),
        "warm_start": np.asarray(state["warm_start"], dtype=np.float64),
        "step_count": np.int64(state["step_count"]),
        "frame_count": np.int64(state["frame_count"]),
        "scene_hash": np.uint64(state["scene_hash"]),
        "num_colliders": np.int64(len(colliders)),
    }
    if "pin_targets" in state:  # where soft pins aim (a state without them: they aim where they are)
        arrays["pin_targets"] = np.asarray(state["pin_targets"], dtype=np.float64).reshape(-1, 3)
    # a sewn garment's welded seams (muslin.seams); BDF2's previous step (integrator="bdf2")
    for key in ("seams_welded", "seams_rest") + BDF2_HISTORY_KEYS:
        if key in state:
            arrays[key] = np.asarray(state[key])
    for i, c in enumerate(colliders):
        arrays[f"collider_{i}"] = np.asarray(c, dtype=np.float64)
    for key, value in (fingerprint or {}).items():
        arrays[f"fingerprint_{key}"] = np.asarray(value)
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)  # the previous checkpoint, if any, is untouched
        raise


# Fingerprint keys that say when the bake ran rather than what it simulated (see
# muslin.scene_bake's fingerprint): a mismatch there is not "another scene".
_TIMING_KEYS = {"frame_start": "first frame", "substeps": "substeps per frame", "frame_rate": "frame rate"}


def _mismatch(key: str, stored, value) -> str:
    """What a differing fingerprint entry means, in the user's terms."""
    was = None if stored is None else stored.tolist()
    now = np.asarray(value).tolist()
    if key == "frame_start" and stored is not None:
        return (f"from a bake of another frame range (it started at frame {was}, this bake starts at "
                f"frame {now})")
    if key in _TIMING_KEYS and stored is not None:
        return f"from a bake with another {_TIMING_KEYS[key]} ({was}, this bake has {now})"
    return f"from another scene ({key} differs: {was} vs {now})"


def checkpoint_frame(path: str | os.PathLike) -> int:
    """The frame the checkpoint at ``path`` was taken after (raises CheckpointError when unreadable)."""
    try:
        with np.load(Path(path), allow_pickle=False) as data:
            return int(data["frame"])
    except Exception as exc:
        raise CheckpointError(f"checkpoint {path} is unreadable ({exc}): bake from the start") from exc


def load_checkpoint(path: str | os.PathLike, fingerprint: Mapping[str, Any] | None = None) -> tuple[dict, int]:
    """(state for Simulator.restore_state, frame it was taken after).  Raises CheckpointError if the
    file is missing or unreadable, or its fingerprint differs from ``fingerprint``."""
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"no checkpoint at {path}: bake from the start instead of resuming")
    try:
        with np.load(path, allow_pickle=False) as data:
            if int(data["format_version"]) != FORMAT_VERSION:
                raise CheckpointError(f"checkpoint {path} has format {int(data['format_version'])}; "
                                      f"this Muslin reads {FORMAT_VERSION}: bake from the start")
            for key, value in (fingerprint or {}).items():
                stored = data.get(f"fingerprint_{key}")
                if stored is None or not np.array_equal(stored, np.asarray(value)):
                    raise CheckpointError(f"checkpoint {path} is {_mismatch(key, stored, value)}: bake from the start")
            state = {
                "positions": data["positions"], "velocities": data["velocities"], "warm_start": data["warm_start"],
                "step_count": int(data["step_count"]), "frame_count": int(data["frame_count"]),
                "scene_hash": int(data["scene_hash"]),
                "collider_positions": [data[f"collider_{i}"] for i in range(int(data["num_colliders"]))],
            }
            for key in ("pin_targets", "seams_welded", "seams_rest") + BDF2_HISTORY_KEYS:
                if key in data:
                    state[key] = data[key]
            return state, int(data["frame"])
    except CheckpointError:
        raise
    except Exception as exc:  # zip errors, missing keys, truncated files
        raise CheckpointError(f"checkpoint {path} is unreadable ({exc}): bake from the start") from exc
