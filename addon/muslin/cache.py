"""PC2 point caches: the per-frame vertex positions Blender's Mesh Cache modifier reads.

File layout (little-endian):

    header   struct "<12siiffi", 32 bytes
             magic        b"POINTCACHE2\\0"
             version      int32, always 1
             num_points   int32, vertices per sample
             start_frame  float32, scene frame of the first sample
             sample_rate  float32, frames between consecutive samples (1.0 = every frame)
             num_samples  int32, samples stored
    samples  num_samples x num_points x 3 float32, xyz per point, in metres

`PC2Writer` appends one sample at a time and rewrites `num_samples` after each, flushing the file,
so a bake killed mid-run leaves a valid cache holding every finished frame. `read_pc2` reads every
whole sample that is physically present: a trailing partial sample, or a header count larger than
the data (both left by an interrupted writer), are tolerated rather than rejected.
"""

from __future__ import annotations

import json
import math
import os
import struct
from pathlib import Path
from typing import Any, BinaryIO, Mapping

import numpy as np

__all__ = ["PC2_MAGIC", "PC2_VERSION", "PC2Writer", "read_pc2", "read_pc2_header", "truncate_pc2",
           "identity_path", "write_cache_identity", "read_cache_identity"]

PC2_MAGIC = b"POINTCACHE2\0"
PC2_VERSION = 1

_HEADER = struct.Struct("<12siiffi")
_NUM_SAMPLES_OFFSET = _HEADER.size - 4  # num_samples is the header's last field
_SAMPLE_DTYPE = np.dtype("<f4")


def _sample_bytes(num_points: int) -> int:
    return num_points * 3 * _SAMPLE_DTYPE.itemsize


def _parse_header(path: Path, raw: bytes, file_size: int) -> dict:
    """Decode and check a header; `raw` is the file's first bytes (at most 32)."""
    if len(raw) < _HEADER.size:
        raise ValueError(
            f"{path}: {file_size} bytes is shorter than the {_HEADER.size}-byte PC2 header; "
            "the file is empty, truncated or not a PC2 point cache"
        )
    magic, version, num_points, start_frame, sample_rate, num_samples = _HEADER.unpack(raw)
    if magic != PC2_MAGIC:
        raise ValueError(f"{path}: not a PC2 point cache (magic {magic!r}, expected {PC2_MAGIC!r})")
    if version != PC2_VERSION:
        raise ValueError(f"{path}: PC2 version {version} is not supported (only {PC2_VERSION})")
    if num_points <= 0 or num_samples < 0:
        raise ValueError(
            f"{path}: corrupt PC2 header (num_points={num_points}, num_samples={num_samples})"
        )
    if not (math.isfinite(start_frame) and math.isfinite(sample_rate) and sample_rate > 0):
        raise ValueError(
            f"{path}: corrupt PC2 header (start_frame={start_frame}, sample_rate={sample_rate}; "
            "both must be finite and sample_rate positive)"
        )
    whole_samples = (file_size - _HEADER.size) // _sample_bytes(num_points)
    return {
        "version": version,
        "num_points": num_points,
        "start_frame": start_frame,
        "sample_rate": sample_rate,
        # As declared by the header; an interrupted writer may leave it ahead of the data.
        "num_samples": num_samples,
        # What read_pc2 returns: whole samples that are both declared and present.
        "num_samples_readable": min(num_samples, whole_samples),
    }


def read_pc2_header(path: str | os.PathLike) -> dict:
    """Read a PC2 header.

    Returns a dict with "version", "num_points", "start_frame", "sample_rate", "num_samples" (as
    declared) and "num_samples_readable" (whole samples actually present, at most "num_samples").
    Raises ValueError naming the file when it is too short or is not a PC2 cache.
    """
    path = Path(path)
    with open(path, "rb") as f:
        raw = f.read(_HEADER.size)
        file_size = os.fstat(f.fileno()).st_size
    return _parse_header(path, raw, file_size)


def read_pc2(path: str | os.PathLike) -> tuple[np.ndarray, dict]:
    """Read a PC2 cache.

    Returns (frames, header): frames is a float32 array of shape (num_samples_readable,
    num_points, 3) in the file's units (metres for Muslin caches), and header is
    `read_pc2_header`'s dict. Trailing bytes of an unfinished sample are ignored.
    """
    path = Path(path)
    header = read_pc2_header(path)
    num_samples, num_points = header["num_samples_readable"], header["num_points"]
    data = np.fromfile(
        path, dtype=_SAMPLE_DTYPE, count=num_samples * num_points * 3, offset=_HEADER.size
    )
    frames = data.reshape(num_samples, num_points, 3).astype(np.float32, copy=False)
    return frames, header


def truncate_pc2(path: str | os.PathLike, num_samples: int) -> None:
    """Cut the PC2 at `path` to its first `num_samples` samples and set its header count to match
    (a bake resumed from an earlier frame continues from there). Raises ValueError when the file
    holds fewer whole samples than `num_samples`."""
    header = read_pc2_header(path)
    if not 0 <= num_samples <= header["num_samples_readable"]:
        raise ValueError(
            f"{path}: cannot keep {num_samples} samples of a cache holding "
            f"{header['num_samples_readable']}"
        )
    with open(path, "r+b") as f:
        f.truncate(_HEADER.size + num_samples * _sample_bytes(header["num_points"]))
    PC2Writer.append(path).close()  # rewrites the header's sample count to match


class PC2Writer:
    """Stream samples into a PC2 cache, one frame at a time.

    `PC2Writer(path, num_points)` creates (or overwrites) `path`; `PC2Writer.append(path)` reopens
    an existing cache to add samples. After every `write_frame` the header count is rewritten and
    the file flushed (and fsync'ed when `fsync=True`, which survives power loss, not just a killed
    process), so readers always see every finished frame.

        with PC2Writer("cloth.pc2", num_points=len(vertices)) as cache:
            cache.write_frame(vertices)          # (num_points, 3) positions in metres
            ...
    """

    def __init__(
        self,
        path: str | os.PathLike,
        num_points: int,
        start_frame: float = 1.0,
        sample_rate: float = 1.0,
        *,
        fsync: bool = False,
    ) -> None:
        """Create `path` holding a header and no samples.

        num_points: vertices per sample (> 0). start_frame: scene frame of the first sample.
        sample_rate: frames between samples (> 0; 1.0 = one sample per frame).
        """
        num_points = _check_num_points(num_points)
        start_frame = _check_float32("start_frame", start_frame)
        sample_rate = _check_float32("sample_rate", sample_rate)
        if not sample_rate > 0:
            raise ValueError(
                f"sample_rate must be a positive number of frames, got {sample_rate!r}"
            )
        path = Path(path)
        header = _HEADER.pack(PC2_MAGIC, PC2_VERSION, num_points, start_frame, sample_rate, 0)
        # Unbuffered: a failed write (a full disk) leaves nothing pending that close() would retry.
        file = open(path, "w+b", buffering=0)
        try:
            _write_all(file, header)
        except BaseException:
            file.close()
            raise
        self._open(path, file, num_points, float(start_frame), float(sample_rate), 0, fsync)

    @classmethod
    def append(
        cls, path: str | os.PathLike, num_points: int | None = None, *, fsync: bool = False
    ) -> PC2Writer:
        """Reopen an existing cache to add samples after its last whole one.

        When `num_points` is given it must match the file's. A partial trailing sample left by an
        interrupted writer is discarded, and the header count is corrected to the data.
        """
        path = Path(path)
        header = read_pc2_header(path)
        if num_points is not None and _check_num_points(num_points) != header["num_points"]:
            raise ValueError(
                f"{path}: cache has {header['num_points']} points but {num_points} were given; "
                "append only to a cache of the same mesh, or start one with PC2Writer(path, ...)"
            )
        writer = cls.__new__(cls)
        file = open(path, "r+b", buffering=0)
        num_samples = header["num_samples_readable"]
        file.truncate(_HEADER.size + num_samples * _sample_bytes(header["num_points"]))
        writer._open(
            path,
            file,
            header["num_points"],
            header["start_frame"],
            header["sample_rate"],
            num_samples,
            fsync,
        )
        return writer

    def _open(
        self,
        path: Path,
        file: BinaryIO,
        num_points: int,
        start_frame: float,
        sample_rate: float,
        num_samples: int,
        fsync: bool,
    ) -> None:
        self._path = path
        self._file: BinaryIO | None = file
        self._num_points = num_points
        self._start_frame = start_frame
        self._sample_rate = sample_rate
        self._num_samples = num_samples
        self._fsync = fsync
        self._commit()

    @property
    def path(self) -> Path:
        return self._path

    @property
    def num_points(self) -> int:
        return self._num_points

    @property
    def start_frame(self) -> float:
        return self._start_frame

    @property
    def sample_rate(self) -> float:
        return self._sample_rate

    @property
    def frames_written(self) -> int:
        """Samples in the file, including any that were there before `append`."""
        return self._num_samples

    @property
    def closed(self) -> bool:
        return self._file is None

    def write_frame(self, positions: np.ndarray) -> None:
        """Append one sample: `positions` is (num_points, 3), metres; stored as float32."""
        if self._file is None:
            raise ValueError(
                f"{self._path}: PC2Writer is closed; open a new one to write more frames"
            )
        sample = np.asarray(positions)
        if sample.shape != (self._num_points, 3):
            raise ValueError(
                f"positions must have shape ({self._num_points}, 3) for this cache, "
                f"got {sample.shape}"
            )
        if not (
            np.issubdtype(sample.dtype, np.floating) or np.issubdtype(sample.dtype, np.integer)
        ):
            raise ValueError(f"positions must be a numeric array, got dtype {sample.dtype}")
        with np.errstate(over="ignore"):  # overflow to inf is reported just below
            sample = np.ascontiguousarray(sample, dtype=_SAMPLE_DTYPE)
        if not np.isfinite(sample).all():
            bad = int(np.flatnonzero(~np.isfinite(sample).all(axis=1))[0])
            raise ValueError(
                f"positions has non-finite values (NaN/inf, or beyond float32 range) first at "
                f"point {bad}; frame {self._num_samples} was not written"
            )
        end = _HEADER.size + self._num_samples * _sample_bytes(self._num_points)
        try:
            self._file.seek(end)
            _write_all(self._file, sample.tobytes())
            self._num_samples += 1
            self._commit()
        except OSError:
            # Keep the file and frames_written at the last whole frame (a full disk, an I/O error).
            self._num_samples = (end - _HEADER.size) // _sample_bytes(self._num_points)
            try:
                self._file.truncate(end)
                self._commit()
            except OSError:
                pass  # the header may still count the old frames, which are all in the file
            raise

    def _commit(self) -> None:
        """Make the data written so far durable: flush it, then publish the sample count."""
        # Data before count: a crash in between leaves an uncounted sample, never a counted hole.
        self._file.flush()
        self._file.seek(_NUM_SAMPLES_OFFSET)
        _write_all(self._file, struct.pack("<i", self._num_samples))
        self._file.flush()
        if self._fsync:
            os.fsync(self._file.fileno())

    def close(self) -> None:
        """Close the file; every written frame is already on disk. Safe to call twice."""
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> PC2Writer:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self.closed else "open"
        return (
            f"PC2Writer({str(self._path)!r}, num_points={self._num_points}, "
            f"frames_written={self._num_samples}, {state})"
        )


def _check_num_points(num_points) -> int:
    if (
        isinstance(num_points, bool)
        or not isinstance(num_points, (int, np.integer))
        or num_points <= 0
    ):
        raise ValueError(f"num_points must be a positive integer, got {num_points!r}")
    if num_points > _MAX_POINTS:
        raise ValueError(
            f"num_points must be at most {_MAX_POINTS} (the PC2 header stores it as int32), "
            f"got {num_points}"
        )
    return int(num_points)


_MAX_POINTS = 2**31 - 1
_FLOAT32_MAX = float(np.finfo(np.float32).max)


def _check_float32(name: str, value) -> float:
    """A header field stored as float32: a finite number within its range."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    value = float(value)
    if not (math.isfinite(value) and abs(value) <= _FLOAT32_MAX):
        raise ValueError(
            f"{name} must be a finite number within float32 range (|x| <= {_FLOAT32_MAX:.3g}), "
            f"got {value!r}"
        )
    return value


def _write_all(file: BinaryIO, data: bytes) -> None:
    """An unbuffered write may be partial; write until done (or raise OSError)."""
    view = memoryview(data)
    while view:
        written = file.write(view)
        if not written:
            raise OSError(f"write returned {written!r}")
        view = view[written:]


# --------------------------------------------------------------------------------------------------
# The cache's identity: which bake of which object wrote it
#
# A PC2 holds positions only, so a cache overwritten by another file's bake of a mesh with the same
# vertex count would play silently. A small JSON file beside it, ``<cache>.json``, says who wrote
# it: a bake id (random, stored on the object too), the .blend, the scene and the object, the vertex
# count, the first frame and the scene digest. Readers compare it with what they expect and name
# the foreign writer in the refusal.

IDENTITY_FORMAT = 1


def identity_path(cache_path: str | os.PathLike) -> Path:
    """Where the identity of the cache at ``cache_path`` lives: ``<cache>.json``."""
    return Path(os.fspath(cache_path) + ".json")


def write_cache_identity(cache_path: str | os.PathLike, identity: Mapping[str, Any]) -> None:
    """Write ``identity`` (JSON-serialisable values) beside the cache, atomically."""
    path = identity_path(cache_path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_text(json.dumps({"format": IDENTITY_FORMAT, **identity}, indent=1, sort_keys=True),
                       encoding="utf-8")
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def read_cache_identity(cache_path: str | os.PathLike) -> dict | None:
    """The identity written beside the cache, or None when there is none (a cache from before
    identities, or written by other software). Raises ValueError when it is unreadable."""
    path = identity_path(cache_path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    try:
        identity = json.loads(text)
    except ValueError as exc:
        raise ValueError(f"{path} is not valid JSON ({exc}); delete it and bake again") from exc
    if not isinstance(identity, dict) or identity.get("format") != IDENTITY_FORMAT:
        raise ValueError(f"{path} is not a Muslin cache identity of format {IDENTITY_FORMAT}; "
                         "delete it and bake again")
    return identity
