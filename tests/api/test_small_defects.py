"""Small input defects: each raises ValueError with a message saying what is wrong, and a failed
write leaves no stray file and no count ahead of the data."""
import errno
import struct

import numpy as np
import pytest

import muslin
from muslin.cache import PC2Writer, read_pc2, read_pc2_header
from muslin.checkpoint import checkpoint_path, save_checkpoint
from tests.helpers.simhelpers import small_sheet

V, T = small_sheet(3)


def test_too_many_threads_says_the_range():
    with pytest.raises(ValueError, match=r"threads must be between 1 and 4096 .*got 5000"):
        muslin.Simulator(muslin.Cloth(V, T), threads=5000)
    sim = muslin.Simulator(muslin.Cloth(V, T))
    with pytest.raises(ValueError, match=r"threads must be between 1 and 4096 .*got 100000"):
        sim.set_threads(100000)
    with pytest.raises(ValueError, match="got 0"):
        sim.set_threads(0)
    sim.set_threads(2)


@pytest.mark.parametrize("kwargs, message", [
    (dict(num_points=2**31), "at most 2147483647"),
    (dict(num_points=4, start_frame=1e40), "start_frame must be a finite number within float32"),
    (dict(num_points=4, sample_rate=1e40), "sample_rate must be a finite number within float32"),
    (dict(num_points=4, sample_rate=float("nan")), "sample_rate must be a finite number"),
])
def test_pc2_writer_header_values(tmp_path, kwargs, message):
    with pytest.raises(ValueError, match=message):
        PC2Writer(tmp_path / "c.pc2", **kwargs)


def test_pc2_header_with_nan_sample_rate_is_rejected(tmp_path):
    path = tmp_path / "nan.pc2"
    path.write_bytes(struct.pack("<12siiffi", b"POINTCACHE2\0", 1, 4, 1.0, float("nan"), 0))
    with pytest.raises(ValueError, match="corrupt PC2 header .*sample_rate=nan"):
        read_pc2_header(path)


class _FullDisk:
    """A file whose writes fail with ENOSPC after `budget` bytes (the rest of it works)."""

    def __init__(self, file, budget):
        self._file, self._budget = file, budget

    def write(self, data):
        data = bytes(data)
        if len(data) > self._budget:
            written = self._file.write(data[: self._budget])
            self._budget = 0
            if written:
                return written
            raise OSError(errno.ENOSPC, "No space left on device")
        self._budget -= len(data)
        return self._file.write(data)

    def __getattr__(self, name):
        return getattr(self._file, name)


@pytest.mark.parametrize("budget", [0, 20, 48])
def test_pc2_writer_after_disk_full(tmp_path, budget):
    path = tmp_path / "c.pc2"
    writer = PC2Writer(path, num_points=4)
    writer.write_frame(np.ones((4, 3)))
    writer._file = _FullDisk(writer._file, budget)
    with pytest.raises(OSError):
        writer.write_frame(np.full((4, 3), 2.0))
    assert writer.frames_written == 1
    writer.close()  # nothing left pending: no second error
    frames, header = read_pc2(path)
    assert header["num_samples"] == 1 and len(frames) == 1
    assert path.stat().st_size == 32 + 48


def test_failed_checkpoint_save_leaves_no_tmp(tmp_path, monkeypatch):
    sim = muslin.Simulator(muslin.Cloth(V, T))
    path = checkpoint_path(tmp_path / "c.pc2")
    save_checkpoint(path, sim.state(), frame=1)
    before = path.read_bytes()

    def fail(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(np, "savez", fail)
    with pytest.raises(OSError):
        save_checkpoint(path, sim.state(), frame=2)
    assert not path.with_name(path.name + ".tmp").exists()
    assert path.read_bytes() == before
