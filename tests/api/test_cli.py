"""The `muslin` command line and its progress bar."""

import io
from importlib.metadata import version

import numpy as np

from muslin.quality import QUALITY_LEVELS
import pytest

import muslin
from muslin.cache import read_pc2
from muslin.cli import main
from muslin.obj_io import read_obj
from muslin.progress import ProgressBar
from muslin.scenes import pinned_sheet
from tests.helpers.commands import run_muslin

GRAVITY_M_S2 = 9.81
FRAME_S = 1.0 / 24.0


@pytest.fixture
def engine():
    from muslin import _engine

    return _engine


def run_demo(out, *extra):
    return main(["demo", "--frames", "3", "--resolution", "12", "--out", str(out), *extra])


def test_help_lists_demo():
    result = run_muslin("--help")
    assert result.returncode == 0, result.stderr
    assert "demo" in result.stdout

    result = run_muslin("demo", "--help")
    assert result.returncode == 0, result.stderr
    for option in ("--out", "--threads", "--frames", "--resolution", "--substeps", "--material"):
        assert option in result.stdout


def test_version():
    result = run_muslin("--version")
    assert result.returncode == 0, result.stderr
    # Last line: an editable install may print its rebuild log first.
    assert result.stdout.splitlines()[-1] == f"muslin {version('muslin')}"


@pytest.mark.parametrize(
    "args, message",
    [
        ([], "required: COMMAND"),
        (["demo", "--frames", "0"], "must be >= 1"),
        (["demo", "--resolution", "x"], "expected an integer"),
    ],
)
def test_bad_arguments_exit_2(args, message):
    result = run_muslin(*args)
    assert result.returncode == 2
    assert message in result.stderr


def test_demo_writes_rest_cache_and_final(engine, tmp_path, capsys):
    out = tmp_path / "demo"
    assert run_demo(out) == 0
    scene = pinned_sheet(resolution=12)

    frames, header = read_pc2(out / "cloth.pc2")
    rest_vertices, rest_faces = read_obj(out / "rest.obj")
    final_vertices, _ = read_obj(out / "final.obj")
    assert frames.shape == (4, 144, 3)
    assert header["start_frame"] == 1.0 and header["sample_rate"] == 1.0
    assert len(rest_vertices) == header["num_points"]
    np.testing.assert_array_equal(rest_faces, scene["triangles"])
    np.testing.assert_allclose(rest_vertices, scene["vertices"], rtol=5e-9, atol=1e-12)
    np.testing.assert_array_equal(frames[0], scene["vertices"].astype(np.float32))
    # OBJ keeps 9 digits, the cache float32: they agree to float32 rounding.
    np.testing.assert_allclose(final_vertices, frames[-1], rtol=1e-7, atol=1e-7)

    # Pins hold still.
    pinned = scene["pinned"]
    np.testing.assert_allclose(
        frames[:, pinned], np.broadcast_to(frames[0, pinned], (4, 2, 3)), atol=1e-6
    )
    # The free part's centre of mass falls, but never faster than implicit-Euler free fall
    # (pins and drag only hold it back): drop after n steps <= g dt^2 n (n + 1) / 2.
    masses = _lumped_masses(scene["vertices"], scene["triangles"])
    free = np.setdiff1d(np.arange(len(masses)), pinned)
    drop = [
        np.average(frames[0, free, 2] - frame[free, 2], weights=masses[free]) for frame in frames
    ]
    for frame, drop_m in enumerate(drop):
        substeps = QUALITY_LEVELS["default"].substeps_per_frame  # the demo's default
        steps, dt = substeps * frame, FRAME_S / substeps
        free_fall_m = GRAVITY_M_S2 * dt**2 * steps * (steps + 1) / 2
        assert drop_m <= free_fall_m * (1 + 1e-6) + 1e-7
        assert drop_m >= 0.25 * free_fall_m

    printed = capsys.readouterr()
    for name in ("rest.obj", "cloth.pc2", "final.obj", "total_seconds", "mean CG iterations"):
        assert name in printed.out
    assert "frames 3/3" in printed.err  # progress: only the final line when stderr is not a TTY


def test_demo_is_identical_across_thread_counts(engine, tmp_path):
    assert run_demo(tmp_path / "one", "--threads", "1") == 0
    assert run_demo(tmp_path / "two", "--threads", "2") == 0
    for name in ("cloth.pc2", "final.obj"):
        assert (tmp_path / "one" / name).read_bytes() == (tmp_path / "two" / name).read_bytes()


def test_demo_failure_keeps_cache_and_exits_1(engine, tmp_path, monkeypatch, capsys):
    real_simulator = muslin.Simulator

    class FailingOnThirdFrame:
        def __init__(self, *args, **kwargs):
            self._sim = real_simulator(*args, **kwargs)
            self._frames = 0

        def __getattr__(self, name):
            return getattr(self._sim, name)

        def advance_frame(self, *args, **kwargs):
            if self._frames == 2:
                raise muslin.SimulationError(
                    "state became non-finite at frame 3 (injected by test)"
                )
            self._frames += 1
            return self._sim.advance_frame(*args, **kwargs)

    monkeypatch.setattr(muslin, "Simulator", FailingOnThirdFrame)
    out = tmp_path / "demo"
    assert run_demo(out) == 1
    frames, header = read_pc2(out / "cloth.pc2")
    assert header["num_samples"] == 3 and frames.shape == (3, 144, 3)  # rest + 2 frames
    assert not (out / "final.obj").exists()
    assert "injected by test" in capsys.readouterr().err


def test_demo_unknown_material_exits_2(engine, tmp_path, capsys):
    assert run_demo(tmp_path, "--material", "unobtainium") == 2
    assert "cotton" in capsys.readouterr().err


class FakeClock:
    def __init__(self):
        self.now_s = 100.0

    def __call__(self):
        return self.now_s


def test_progress_is_silent_off_tty_until_finish():
    stream, clock = io.StringIO(), FakeClock()
    bar = ProgressBar(4, stream=stream, clock=clock)
    clock.now_s += 2.0
    bar.advance()
    assert stream.getvalue() == ""
    assert bar.line().endswith("25%  0:02 ETA 0:06  0.5 fps")  # 1 frame in 2 s, 3 left
    clock.now_s += 6.0
    bar.advance(3)
    bar.finish()
    bar.finish()
    assert stream.getvalue() == f"frames 4/4 [{'=' * 30}] 100%  0:08  0.5 fps\n"


def test_progress_redraws_in_place_on_tty():
    class Terminal(io.StringIO):
        def isatty(self):
            return True

    stream, clock = Terminal(), FakeClock()
    with ProgressBar(2, stream=stream, clock=clock) as bar:
        for _ in range(2):
            clock.now_s += 1.0
            bar.advance()
    lines = stream.getvalue().split("\r")[1:]
    assert [line.split(" [")[0] for line in lines] == ["frames 1/2", "frames 2/2", "frames 2/2"]
    assert stream.getvalue().endswith("\n") and stream.getvalue().count("\n") == 1


def _lumped_masses(vertices, triangles):
    """Per-vertex area share (a third of each adjacent triangle), proportional to lumped mass."""
    corners = vertices[triangles]
    areas = 0.5 * np.linalg.norm(
        np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1
    )
    return np.bincount(
        triangles.ravel(), weights=np.repeat(areas / 3.0, 3), minlength=len(vertices)
    )
