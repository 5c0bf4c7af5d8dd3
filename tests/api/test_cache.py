"""PC2 cache I/O, checked byte for byte against the format's struct layout."""

import os
import struct
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from muslin.cache import PC2Writer, read_pc2, read_pc2_header

NUM_POINTS = 7
SAMPLE_BYTES = NUM_POINTS * 3 * 4
HEADER_BYTES = 32


def random_frames(num_frames, seed=0):
    """(num_frames, NUM_POINTS, 3) float64 positions in metres."""
    return np.random.default_rng(seed).normal(scale=2.0, size=(num_frames, NUM_POINTS, 3))


def write_cache(path, frames, **kwargs):
    with PC2Writer(path, NUM_POINTS, **kwargs) as writer:
        for frame in frames:
            writer.write_frame(frame)
    return writer


def test_round_trip_matches_float32_and_reference_layout(tmp_path):
    path = tmp_path / "cloth.pc2"
    frames = random_frames(5)
    writer = write_cache(path, frames, start_frame=3.0, sample_rate=0.5)
    assert writer.frames_written == 5 and writer.closed

    read, header = read_pc2(path)
    assert read.dtype == np.float32 and read.shape == (5, NUM_POINTS, 3)
    np.testing.assert_array_equal(read, frames.astype(np.float32))
    assert header == {
        "version": 1,
        "num_points": NUM_POINTS,
        "start_frame": 3.0,
        "sample_rate": 0.5,
        "num_samples": 5,
        "num_samples_readable": 5,
    }
    expected = struct.pack("<12siiffi", b"POINTCACHE2\0", 1, NUM_POINTS, 3.0, 0.5, 5)
    expected += frames.astype("<f4").tobytes()
    assert path.read_bytes() == expected


def test_header_is_valid_after_every_frame(tmp_path):
    path = tmp_path / "cloth.pc2"
    frames = random_frames(3)
    with PC2Writer(path, NUM_POINTS) as writer:
        assert read_pc2_header(path)["num_samples"] == 0
        for count, frame in enumerate(frames, start=1):
            writer.write_frame(frame)
            read, header = read_pc2(path)  # while the writer is still open
            assert writer.frames_written == header["num_samples"] == count
            np.testing.assert_array_equal(read, frames[:count].astype(np.float32))


def test_killed_writer_leaves_every_finished_frame(tmp_path):
    path = tmp_path / "killed.pc2"
    script = textwrap.dedent(
        f"""
        import os, numpy as np
        from muslin.cache import PC2Writer
        writer = PC2Writer({str(path)!r}, {NUM_POINTS})
        for k in range(3):
            writer.write_frame(np.full(({NUM_POINTS}, 3), float(k)))
        os._exit(0)  # no close(), no interpreter cleanup
        """
    )
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([_package_root(), os.environ.get("PYTHONPATH", "")])
    )
    subprocess.run([sys.executable, "-c", script], check=True, env=env)
    read, header = read_pc2(path)
    assert header["num_samples"] == 3
    np.testing.assert_array_equal(read[:, 0, 0], [0.0, 1.0, 2.0])


def test_truncated_mid_frame_reads_whole_frames(tmp_path):
    path = tmp_path / "cloth.pc2"
    frames = random_frames(3)
    write_cache(path, frames)
    with open(path, "r+b") as f:
        f.truncate(HEADER_BYTES + 2 * SAMPLE_BYTES + SAMPLE_BYTES // 2)
    read, header = read_pc2(path)
    assert header["num_samples"] == 3 and header["num_samples_readable"] == 2
    np.testing.assert_array_equal(read, frames[:2].astype(np.float32))


def test_header_count_beyond_data_reads_the_data(tmp_path):
    path = tmp_path / "cloth.pc2"
    frames = random_frames(2)
    write_cache(path, frames)
    with open(path, "r+b") as f:
        f.seek(HEADER_BYTES - 4)
        f.write(struct.pack("<i", 10))
    read, header = read_pc2(path)
    assert header["num_samples"] == 10 and header["num_samples_readable"] == 2
    np.testing.assert_array_equal(read, frames.astype(np.float32))


def test_append_continues_the_cache(tmp_path):
    path = tmp_path / "cloth.pc2"
    frames = random_frames(5)
    write_cache(path, frames[:2], start_frame=10.0)
    with PC2Writer.append(path, NUM_POINTS) as writer:
        assert writer.frames_written == 2 and writer.start_frame == 10.0
        for frame in frames[2:]:
            writer.write_frame(frame)
        assert writer.frames_written == 5
    read, header = read_pc2(path)
    assert header["start_frame"] == 10.0
    np.testing.assert_array_equal(read, frames.astype(np.float32))


def test_append_after_interrupted_write_drops_partial_frame(tmp_path):
    path = tmp_path / "cloth.pc2"
    frames = random_frames(4)
    write_cache(path, frames[:3])
    with open(path, "r+b") as f:
        f.truncate(HEADER_BYTES + 2 * SAMPLE_BYTES + 5)  # frame 2 half written
    with PC2Writer.append(path) as writer:
        assert writer.frames_written == 2
        writer.write_frame(frames[3])
    read, header = read_pc2(path)
    assert header["num_samples"] == header["num_samples_readable"] == 3
    np.testing.assert_array_equal(read, frames[[0, 1, 3]].astype(np.float32))
    assert path.stat().st_size == HEADER_BYTES + 3 * SAMPLE_BYTES


def test_append_rejects_other_point_count(tmp_path):
    path = tmp_path / "cloth.pc2"
    write_cache(path, random_frames(1))
    with pytest.raises(ValueError, match=f"cache has {NUM_POINTS} points but 8 were given"):
        PC2Writer.append(path, 8)


@pytest.mark.parametrize("shape", [(NUM_POINTS, 2), (NUM_POINTS + 1, 3), (NUM_POINTS * 3,)])
def test_write_rejects_wrong_shape(tmp_path, shape):
    with PC2Writer(tmp_path / "cloth.pc2", NUM_POINTS) as writer:
        with pytest.raises(ValueError, match=rf"shape \({NUM_POINTS}, 3\)"):
            writer.write_frame(np.zeros(shape))
        assert writer.frames_written == 0


@pytest.mark.parametrize("bad_value", [np.nan, np.inf, 1e39])  # 1e39 overflows float32
def test_write_rejects_non_finite_and_keeps_file_valid(tmp_path, bad_value):
    path = tmp_path / "cloth.pc2"
    frames = random_frames(2)
    with PC2Writer(path, NUM_POINTS) as writer:
        writer.write_frame(frames[0])
        bad = frames[1].copy()
        bad[4, 1] = bad_value
        with pytest.raises(ValueError, match="non-finite.*point 4"):
            writer.write_frame(bad)
        assert writer.frames_written == 1
    read, _ = read_pc2(path)
    np.testing.assert_array_equal(read, frames[:1].astype(np.float32))


def test_write_after_close_raises(tmp_path):
    writer = write_cache(tmp_path / "cloth.pc2", [])
    with pytest.raises(ValueError, match="closed"):
        writer.write_frame(np.zeros((NUM_POINTS, 3)))


@pytest.mark.parametrize("num_points", [0, -3, 2.5, True])
def test_writer_rejects_bad_point_count(tmp_path, num_points):
    with pytest.raises(ValueError, match="num_points must be a positive integer"):
        PC2Writer(tmp_path / "cloth.pc2", num_points)


def test_wrong_magic_names_the_file(tmp_path):
    path = tmp_path / "not_a_cache.pc2"
    path.write_bytes(struct.pack("<12siiffi", b"POINTCACHE3\0", 1, NUM_POINTS, 1.0, 1.0, 0))
    with pytest.raises(ValueError, match="not_a_cache.pc2: not a PC2 point cache"):
        read_pc2(path)


@pytest.mark.parametrize("size", [0, 31])
def test_short_header_names_the_file(tmp_path, size):
    path = tmp_path / "short.pc2"
    path.write_bytes(b"POINTCACHE2\0" + bytes(20))
    with open(path, "r+b") as f:
        f.truncate(size)
    with pytest.raises(ValueError, match="short.pc2: .*shorter than the 32-byte PC2 header"):
        read_pc2_header(path)
    with pytest.raises(ValueError, match="short.pc2"):
        PC2Writer.append(path)


def _package_root() -> str:
    """The folder holding the `muslin` package under test, for subprocesses."""
    import muslin

    return str(Path(list(muslin.__path__)[0]).parent)


def test_truncate_pc2_keeps_the_first_samples_and_fixes_the_header(tmp_path):
    from muslin.cache import truncate_pc2

    path = tmp_path / "c.pc2"
    frames = np.arange(5 * 2 * 3, dtype=np.float32).reshape(5, 2, 3)
    with PC2Writer(path, num_points=2, start_frame=3.0) as cache:
        for frame in frames:
            cache.write_frame(frame)
    truncate_pc2(path, 3)
    kept, header = read_pc2(path)
    assert header["num_samples"] == 3 and header["start_frame"] == 3.0
    np.testing.assert_array_equal(kept, frames[:3])
    with pytest.raises(ValueError, match="cannot keep 4 samples of a cache holding 3"):
        truncate_pc2(path, 4)
