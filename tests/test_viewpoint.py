"""The viewpoint study: a D trained on an expert filmed from another camera pays a perfect
imitator filmed from the imitator's camera less than a D trained with matched cameras."""

import pytest
import torch

import numpy as np

from ifo_kit.research.viewpoint import (CAMERA_RANGE, COLUMNS, VIEWS, StudySize, random_camera,
                                        run_study, summarize)

TINY = StudySize(expert_episodes=1, random_episodes=15, test_expert_episodes=1,
                 test_random_episodes=10, d_steps=80)


@pytest.mark.slow
def test_a_camera_change_takes_the_reward_margin_away():
    torch.set_num_threads(1)
    study = run_study("Hopper-v5", views=("matched", "all"), remedies=("none",), seeds=(0,),
                      size=TINY, progress=False)
    assert list(study.columns) == list(COLUMNS) and len(study) == 2
    by_view = study.set_index("view")
    # matched cameras: the held-out expert is paid more than the random policy ...
    assert by_view.loc["matched", "reward_margin"] > 1.0
    assert by_view.loc["matched", "called_expert"] > 0.5
    # ... the 'all' camera change leaves a fraction of that margin
    assert by_view.loc["all", "reward_margin"] < 0.5 * by_view.loc["matched", "reward_margin"]
    assert by_view.loc["all", "called_expert"] < by_view.loc["matched", "called_expert"]
    summary = summarize(study)
    assert summary["reward_margin_count"].tolist() == [1, 1]


def test_random_cameras_stay_in_their_range_and_repeat_with_the_seed():
    cameras = [random_camera(np.random.default_rng(3)) for _ in range(2)]
    assert cameras[0] == cameras[1]
    many = [random_camera(np.random.default_rng(s)) for s in range(50)]
    for key in ("azimuth", "elevation", "distance"):
        low, high = CAMERA_RANGE[key]
        values = [c[key] for c in many]
        assert low <= min(values) and max(values) <= high and np.std(values) > 0
    # the study's 'all' camera lies inside the range: the remedy may cover it
    for key in ("azimuth", "elevation", "distance"):
        low, high = CAMERA_RANGE[key]
        assert low <= VIEWS["all"][key] <= high


def test_unknown_views_and_remedies_are_refused():
    with pytest.raises(ValueError, match="unknown view"):
        run_study("Hopper-v5", views=("sideways",), size=TINY, progress=False)
    with pytest.raises(ValueError, match="unknown remedy"):
        run_study("Hopper-v5", remedies=("hope",), size=TINY, progress=False)
    assert set(VIEWS) >= {"matched", "all"} and VIEWS["matched"] is None
