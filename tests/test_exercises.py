"""Each exercise check rejects the stub and wrong answers and accepts the reference
solution; checked without executing a notebook."""

import numpy as np
import pytest
import torch

from ifo_kit import exercises
from ifo_kit.exercises import EXERCISES, ExerciseNotDone, WrongAnswer, check
from ifo_kit.exercises.solutions import SOLUTIONS

#: the exercises answered with a value (a set), not a function
VALUE_ANSWERS = ("05.video_only_policies", "06.viewpoint_fields")

#: what a notebook hands the checks that need its runs
CONTEXT = {"05.video_only_policies": {"declared": {"proprio": "state", "gaifo": "pixels",
                                                   "bco": "pixels", "tcn": "pixels",
                                                   "gail": "state", "gaifo-state": "state"}}}


def stub(*args, **kwargs):
    raise NotImplementedError("your code here")


def returns_zero(*args, **kwargs):
    return 0


#: the likeliest wrong answer of each exercise, as its check's comment names it
LIKELY_SLIPS = {
    "01.normalized_score": lambda R, e, r: (R - r) / e,
    "01.stderr": lambda x: np.std(x) / np.sqrt(len(x)),
    "01.episodes_needed": lambda sigma, target: int((sigma / target) ** 2),
    "02.stack_indices": lambda T: np.array([[t + k for k in (-2, -1, 0, 1)] for t in range(T)]),
    "02.stack_span_seconds": lambda dt: 4 * dt,
    "03.reward_from_logits": lambda logits: -torch.log(torch.sigmoid(logits)),
    "03.reward_if_expert_is_one": lambda flipped: torch.nn.functional.softplus(-flipped),
    "04.relabel": lambda buffer, learned: learned,
    "04.survival_return": lambda c, gamma, T: c * T,
    "05.iqm": lambda scores: float(np.mean(scores)),
    "05.video_only_policies": {"proprio", "gaifo", "bco", "tcn"},
    # the margin of D's probabilities, not of the reward -log D
    "06.reward_margin": lambda p, r: (torch.sigmoid(torch.as_tensor(p)).mean()
                                      - torch.sigmoid(torch.as_tensor(r)).mean()).item(),
    "06.viewpoint_fields": {"distance", "elevation", "azimuth", "robot_rgb"},
}


@pytest.fixture(autouse=True)
def solutions_off(monkeypatch):
    monkeypatch.delenv(exercises.SOLUTIONS_ENV, raising=False)


def test_every_exercise_has_a_solution_and_a_likely_slip():
    assert set(EXERCISES) == set(SOLUTIONS) == set(LIKELY_SLIPS)


@pytest.mark.parametrize("key", sorted(EXERCISES))
def test_check_accepts_the_reference_solution(key, capsys):
    check(key, SOLUTIONS[key], **CONTEXT.get(key, {}))
    assert capsys.readouterr().out.startswith(f"Exercise {key}: correct")


@pytest.mark.parametrize("key", sorted(EXERCISES))
def test_check_rejects_the_stub(key):
    answer = ... if key in VALUE_ANSWERS else stub
    with pytest.raises(ExerciseNotDone, match=f"Exercise {key} is yours to write"):
        check(key, answer, **CONTEXT.get(key, {}))


@pytest.mark.parametrize("key", sorted(EXERCISES))
def test_check_rejects_zero_and_the_likeliest_slip(key):
    wrong = set() if key in VALUE_ANSWERS else returns_zero
    for answer in (wrong, LIKELY_SLIPS[key]):
        with pytest.raises(WrongAnswer, match="expected"):
            check(key, answer, **CONTEXT.get(key, {}))


def test_a_function_body_of_ellipsis_is_a_wrong_answer():
    def empty(R, R_expert, R_random):
        ...
    with pytest.raises(WrongAnswer, match="got None"):
        check("01.normalized_score", empty)


def test_solutions_env_makes_check_test_the_reference_solution(monkeypatch, capsys):
    monkeypatch.setenv(exercises.SOLUTIONS_ENV, "1")
    check("01.stderr", stub)
    assert "reference solution was checked" in capsys.readouterr().out


def test_unknown_exercise_is_a_key_error():
    with pytest.raises(KeyError):
        check("99.nothing", stub)


def test_reveal_prints_guess_beside_measurement(capsys):
    exercises.reveal(0.5, 0.875, "accuracy")
    exercises.reveal(None, 0.875, "accuracy")
    out = capsys.readouterr().out
    assert "you guessed 0.5, measured 0.875" in out and "No guess written" in out
