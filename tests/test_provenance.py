"""Which expert made the demos travels from the expert to the demo file, the run's record
and the results table, and rows of a replaced expert never enter a figure or a claim."""

import csv

from ifo_kit import load_expert
from ifo_kit.demos import load_demos, record_demos
from ifo_kit.train import train_imitator
from ifo_kit.results import (COLUMNS, append_rows, comparison_table, load_results,
                             published_runs, shipped_expert, survival_runs)
from synthetic_tables import run

ENV = "InvertedPendulum-v5"


def test_fingerprint_names_the_parameters():
    expert = load_expert(ENV)
    assert len(expert.fingerprint) == 12 and expert.fingerprint == shipped_expert(ENV)
    assert load_expert(ENV).fingerprint == expert.fingerprint  # stable across loads
    expert.obs_mean = expert.obs_mean + 1e-3  # other statistics: another expert
    assert expert.fingerprint != shipped_expert(ENV)
    assert shipped_expert("Hopper-v5") not in (None, shipped_expert(ENV))


def test_demos_and_records_carry_the_expert(tmp_path):
    expert = load_expert(ENV)
    demos = record_demos(expert, ENV, 1, seed=0, progress=False)
    assert demos.meta["expert"] == expert.fingerprint
    demos.save(tmp_path / "demos.npz")
    video = load_demos(tmp_path / "demos.npz", env_id=ENV).video_only()
    assert video.expert == expert.fingerprint
    record = train_imitator(ENV, video, steps=256, seed=0, out_dir=tmp_path / "run",
                            ppo_overrides={"n_steps": 256, "batch_size": 64},
                            eval_episodes=1, curve_episodes=1, progress_bar=False)
    assert record["expert"] == expert.fingerprint
    append_rows([{**run(ENV, "proprio", 1, 0, 0.5), "expert": record["expert"]}],
                tmp_path / "table.csv")
    with open(tmp_path / "table.csv") as handle:
        assert next(csv.reader(handle)) == list(COLUMNS)


def test_rows_of_a_replaced_expert_are_stale_everywhere(tmp_path):
    current, old = shipped_expert(ENV), "0123456789ab"
    rows = [{**run(ENV, "proprio", 1, seed, 0.9), "expert": current} for seed in range(3)]
    rows += [{**run(ENV, "proprio", 1, seed, 0.1), "expert": old} for seed in range(3, 6)]
    rows += [{**run(ENV, "proprio", 1, seed, 0.3, control="constant-reward"), "expert": old}
             for seed in range(3)]
    rows += [{**run(ENV, "gaifo", 1, seed, 0.4), "expert": ""} for seed in range(3)]
    append_rows(rows, tmp_path / "table.csv")
    table = load_results(tmp_path / "table.csv")
    assert table["stale"].tolist() == [False] * 3 + [True] * 9
    published = published_runs(table)
    assert sorted(published["seed"]) == [0, 1, 2] and set(published["method"]) == {"proprio"}
    assert survival_runs(table).empty
    cells = comparison_table(table)
    assert cells["mean"].tolist() == [0.9]  # only the shipped expert's three seeds


def test_video_from_another_camera_is_a_variant_named_by_its_change(tmp_path):
    from ifo_kit.results import variant_of
    from ifo_kit.runs import demo_camera

    expert = load_expert(ENV)
    demos = record_demos(expert, ENV, 1, seed=0, progress=False,
                         camera={"azimuth": 60.0, "robot_rgb": (1.0, 1.0, 1.0)})
    demos.save(tmp_path / "side.npz")
    video = load_demos(tmp_path / "side.npz", env_id=ENV).video_only()
    assert video.camera["azimuth"] == 60.0 and demo_camera(video) == video.camera
    assert demo_camera(record_demos(expert, ENV, 1, seed=0, progress=False).video_only()) is None
    record = train_imitator(ENV, video, steps=256, seed=0, out_dir=tmp_path / "run",
                            ppo_overrides={"n_steps": 256, "batch_size": 64},
                            eval_episodes=1, curve_episodes=1, progress_bar=False)
    assert variant_of(record) == ("ppo.batch_size=64;ppo.n_steps=256;"
                                  "expert_camera=azimuth:60,robot_rgb:1/1/1")
