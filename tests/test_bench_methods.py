"""bench methods: each method's env steps/s beside the paper's method, from one process."""

import pytest

from ifo_kit.bench import bench_methods


@pytest.mark.slow
def test_bench_methods_times_each_method_against_proprio(capsys):
    rows = bench_methods("InvertedPendulum-v5", methods=("proprio", "gaifo"), steps=512,
                         budget=100_000)
    assert [r["method"] for r in rows] == ["proprio", "gaifo"]
    proprio, gaifo = rows
    assert proprio["slowdown"] == 1.0 and proprio["steps"] == gaifo["steps"] == 512
    for row in rows:
        assert row["sps"] > 0
        assert row["budget_hours"] == pytest.approx(100_000 / row["sps"] / 3600)
    assert gaifo["slowdown"] == pytest.approx(proprio["sps"] / gaifo["sps"])
    table = capsys.readouterr().out
    assert "x proprio" in table and "gaifo" in table
