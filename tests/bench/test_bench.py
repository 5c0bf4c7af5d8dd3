"""`muslin bench solver`: a smoke test at a tiny scale (no timing assertions)."""

import json
import math

import pytest

from muslin import scenes
from muslin.bench import solver as bench_solver
from tests.helpers.commands import run_muslin


def positive(value):
    return isinstance(value, (int, float)) and math.isfinite(value) and value > 0


def test_bench_solver_quick_json(tmp_path):
    out = tmp_path / "bench.json"
    result = run_muslin("bench", "solver", "--quick", "--scale", "0.1", "--threads", "2",
                        "--json", str(out))
    assert result.returncode == 0, result.stderr
    assert "thread scaling" in result.stdout and "STREAM triad" in result.stdout
    data = json.loads(out.read_text())

    threads = data["meta"]["threads"]
    assert threads == [1, 2]
    ends = {"1", str(max(threads))}
    assert set(data["scenes"]) == {"ribbon", "garment", "large_sheet"}
    scaling = data["scaling"]
    assert {r["preconditioner"] for r in scaling["rows"]} == {"amg", "ssor"}
    for row in scaling["rows"]:
        assert row["vertices"] > 0 and row["cg_iterations_per_step"] > 0 and positive(row["solve_ms_per_step"])
    assert all(isinstance(e, float) for e in scaling["exponents"].values())
    assert "solve time ~ vertices^" in result.stdout
    for kind in ("dram", "in_cache"):
        for t in threads:
            assert positive(data["triad"][kind]["gbps"][str(t)])
    for name, scene in data["scenes"].items():
        assert scene["vertices"] > 0 and scene["matrix_blocks"] > 0
        for t in threads:
            row = scene["threads"][str(t)]
            for phase in bench_solver.PHASES:
                assert positive(row["ms_per_step"][phase]), (name, t, phase)
                assert positive(row["speedup_vs_1_thread"][phase]), (name, t, phase)
        for pc in bench_solver.PRECONDITIONERS:
            assert set(scene["preconditioners"][pc]) == ends
            for row in scene["preconditioners"][pc].values():
                assert row["iterations_per_step"] > 0, (name, pc)
                assert positive(row["ms_per_step"]["solve"])
        for precision in bench_solver.PRECISIONS:
            assert set(scene["precision"][precision]) == ends
            for row in scene["precision"][precision].values():
                assert positive(row["spmv_seconds_per_spmv"]) and positive(row["ms_per_step"]["solve"])
                assert row["iterations_per_step"] > 0
            for t, entry in scene["bandwidth"][precision].items():
                for key in ("spmv_bytes", "spmv_gbps", "triad_dram_gbps", "triad_in_cache_gbps",
                            "fraction_of_triad_dram", "fraction_of_triad_in_cache"):
                    assert positive(entry[key]), (name, precision, t, key)
        assert set(scene["bandwidth"]["float32"]) == {str(t) for t in threads}
        # Thread counts never change the result: same work in every configuration of a group.
        assert scene["identical_work_across_threads"], name
    assert data["targets"]


def test_bench_help():
    result = run_muslin("bench", "--help")
    assert result.returncode == 0, result.stderr
    assert "solver" in result.stdout
    result = run_muslin("bench", "solver", "--help")
    assert result.returncode == 0, result.stderr
    for option in ("--quick", "--json", "--threads"):
        assert option in result.stdout
    assert "--scale" not in result.stdout  # the smoke-test knob stays hidden


def test_ribbon_scene():
    scene = scenes.ribbon()
    vertices, triangles, pinned = scene["vertices"], scene["triangles"], scene["pinned"]
    assert 4000 <= len(vertices) <= 4300
    assert vertices.dtype.name == "float64" and triangles.dtype.name == "int32"
    assert triangles.min() == 0 and triangles.max() == len(vertices) - 1
    # 0.05 m wide, 2.00 m long (in its tilted plane), hanging below its pinned top row.
    extent = vertices.max(axis=0) - vertices.min(axis=0)
    assert math.isclose(extent[0], 0.05, rel_tol=1e-9)
    assert math.isclose(math.hypot(extent[1], extent[2]), 2.0, rel_tol=1e-9)
    assert extent[1] > 0.1  # tilted out of the vertical, so it swings
    top = vertices[:, 2].max()
    assert set(pinned.tolist()) == set(map(int, (vertices[:, 2] == top).nonzero()[0]))
    assert len(pinned) == 11 and scene["name"] == "ribbon"


def test_large_sheet_scene():
    scene = scenes.large_sheet()
    assert len(scene["vertices"]) >= 250_000
    assert len(scene["pinned"]) == 2 and scene["name"] == "large_sheet"
    small = scenes.large_sheet(5)
    reference = scenes.pinned_sheet(5)
    assert (small["vertices"] == reference["vertices"]).all()
    assert (small["pinned"] == reference["pinned"]).all()


def test_the_scaling_exponent_is_the_log_log_slope():
    from muslin.bench.solver_scaling import fitted_exponent
    assert fitted_exponent([1e3, 1e4, 1e5], [2.0, 20.0, 200.0]) == pytest.approx(1.0)
    assert fitted_exponent([1e3, 4e3], [1.0, 8.0]) == pytest.approx(1.5)
    assert fitted_exponent([1e3], [1.0]) is None
