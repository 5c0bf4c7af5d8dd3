"""`muslin bench collisions`: a smoke test at a tiny scale (no timing assertions)."""
import json
import math

from muslin.bench import collisions as bench_collisions
from tests.helpers.commands import run_muslin


def finite(value):
    return isinstance(value, (int, float)) and math.isfinite(value) and value >= 0


def test_bench_collisions_quick_json(tmp_path):
    out = tmp_path / "bench.json"
    result = run_muslin("bench", "collisions", "--quick", "--scale", "0.05", "--frames", "3", "--threads", "2",
                        "--json", str(out))
    assert result.returncode == 0, result.stderr
    assert "ms per step" in result.stdout and "work-estimate error" in result.stdout
    data = json.loads(out.read_text())
    assert data["meta"]["threads"] == [1, 2]
    assert set(data["scenes"]) == {"dress", "ribbon"}
    for name, scene in data["scenes"].items():
        assert scene["cloth_vertices"] > 0 and scene["collider_vertices"] > 0 and scene["steps"] == 30
        assert scene["identical_results"], name  # strategy and thread count never change the result
        assert set(scene["strategies"]) == set(bench_collisions.STRATEGIES)
        for strategy, rows in scene["strategies"].items():
            assert set(rows) == {"1", "2"}
            for t, row in rows.items():
                for phase in bench_collisions.COLL_PHASES:
                    assert finite(row["ms_per_step"][phase]) and finite(row["speedup_vs_1_thread"][phase]), (name, t, phase)
                assert row["ms_per_step"]["step"] > 0 and finite(row["coll_handling_vs_randomized"])
        ot = scene["over_time"]
        assert len(ot["time_s"]) == 3 and len(ot["estimate_error"]) == 3
        assert ot["estimate_error"][0] is None or finite(abs(ot["estimate_error"][0]))
        assert all(finite(x) for key in ot if key != "estimate_error" for x in ot[key])
        # The pair funnel narrows: candidates -> exact tests (a few per candidate) -> contacts.
        fn = scene["funnel_per_step"]
        assert set(fn) == set(bench_collisions.FUNNEL)
        assert all(finite(x) and x >= 0 for x in fn.values()) and fn["cloth_refits"] >= 1
        assert fn["contacts"] <= fn["exact_tests"]
        # Curvature culling only removes candidates (the run with it off has at least as many).
        before = scene["unculled_funnel_per_step"]
        assert set(before) == set(fn) and before["culled_regions"] == 0
        assert before["candidate_pairs"] >= fn["candidate_pairs"] and finite(scene["unculled_coll_handling_ms_per_step"])
        if name == "dress":  # the ribbon at this scale touches nothing in 3 frames
            assert fn["candidate_pairs"] > 0 and fn["exact_tests"] > 0
    assert "pairs per step" in result.stdout and "curvature culling (1 thread), off -> on" in result.stdout
