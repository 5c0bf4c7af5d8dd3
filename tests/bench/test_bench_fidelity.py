"""`muslin bench fidelity`: the cantilever table runs from the CLI and measures what the tests gate."""

import json

from tests.helpers.commands import run_muslin


def test_bench_fidelity_quick_json(tmp_path):
    out = tmp_path / "fidelity.json"
    result = run_muslin("bench", "fidelity", "--quick", "--kinds", "one-way", "--json", str(out))
    assert result.returncode == 0, result.stderr
    assert "H/W" in result.stdout and "one-way" in result.stdout
    rows = json.loads(out.read_text())["cantilever"]
    assert [(r["kind"], r["gamma"]) for r in rows] == [("one-way", 1.0), ("one-way", 100.0)]
    for r in rows:
        assert abs(r["relative_error"]) < 0.05, r
        assert r["relative_error"] == r["h_over_w"] / r["reference"] - 1.0
    cusick = json.loads(out.read_text())["cusick"]
    assert [r["material"] for r in cusick] == ["cotton"]
    assert 0.0 < cusick[0]["dc"] < 100.0 and cusick[0]["band"] == [50.0, 80.0]
    assert cusick[0]["spacing_m"] == 0.01 and cusick[0]["descent_drag"] is None  # cotton resolves at 1 cm, dropped
    assert "Cusick" in result.stdout and "Orthotropic" in result.stdout
    for row in json.loads(out.read_text())["orthotropic"]:
        for set_value, measured in zip(row["set"], row["measured"]):
            assert abs(measured / set_value - 1.0) < 0.01, row
