"""The viewpoint study: a D trained on an expert filmed from another camera pays a perfect
imitator filmed from the imitator's camera less than a D trained with matched cameras."""

import pytest
import torch

from ifo_kit.viewpoint import COLUMNS, VIEWS, StudySize, run_study, summarize

TINY = StudySize(expert_episodes=1, random_episodes=15, test_expert_episodes=1,
                 test_random_episodes=10, d_steps=80)


def test_a_camera_change_takes_the_reward_margin_away():
    torch.set_num_threads(1)
    study = run_study("Hopper-v5", views=("matched", "all"), augment=(False,), seeds=(0,),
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


def test_unknown_views_are_refused():
    with pytest.raises(ValueError, match="unknown view"):
        run_study("Hopper-v5", views=("sideways",), size=TINY, progress=False)
    assert set(VIEWS) >= {"matched", "all"} and VIEWS["matched"] is None
