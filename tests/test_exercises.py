"""Each exercise check accepts the reference solution, reports the stub as not done (and
hands the lesson the reference), rejects likely wrong answers, and never shows the answer
in its feedback; checked without executing a notebook."""

import inspect
import re

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from ifo_kit import exercises
from ifo_kit.envs import frame_stacks as kit_frame_stacks
from ifo_kit.exercises import EXERCISES, WrongAnswer, check
from ifo_kit.exercises import solutions
from ifo_kit.exercises.solutions import SOLUTIONS

#: the exercises answered with a value (a set), not a function
VALUE_ANSWERS = ("06.viewpoint_fields",)

#: what a notebook hands the checks that need its runs (none need any today)
CONTEXT = {}


def stub(*args, **kwargs):
    raise NotImplementedError("your code here")


def t(x):
    return torch.as_tensor(x)


# ------------------------------------------------------------------ likely wrong answers

def _surrogate(pick, sign=-1.0, reduce="mean", clip_product=False):
    def answer(ratio, advantage, eps):
        ratio, advantage = t(ratio), t(advantage)
        if clip_product:
            clipped = torch.clamp(ratio * advantage, 1 - eps, 1 + eps)
        else:
            clipped = torch.clamp(ratio, 1 - eps, 1 + eps) * advantage
        terms = pick(ratio * advantage, clipped)
        return sign * (terms.mean() if reduce == "mean" else terms.sum())
    return answer


def _stacks_crossing_resets(frames, starts, k=4):
    index = np.maximum(np.arange(len(frames))[:, None] + np.arange(1 - k, 1), 0)
    return np.asarray(frames)[index]


def _stacks_newest_first(frames, starts, k=4):
    return solutions.frame_stacks(frames, starts, k)[:, ::-1]


def _stacks_one_per_transition(frames, starts, k=4):
    bounds = [*np.flatnonzero(starts), len(frames)]
    return np.concatenate([kit_frame_stacks(np.asarray(frames)[a:b])
                           for a, b in zip(bounds[:-1], bounds[1:]) if b - a > 1])


def _stacks_fixed_k(frames, starts, k=4):
    return solutions.frame_stacks(frames, starts, 4)


def _relabel_env_major(stacks, logits_fn, rewards):
    T, n = rewards.shape
    flat = np.asarray(stacks).transpose(1, 0, 2, 3, 4).reshape(T * n, 4, 64, 64)
    return rewards + F.softplus(-t(logits_fn(flat))).numpy().reshape(T, n)


def _relabel_with(reward_of_logits, keep_buffer=True):
    def answer(stacks, logits_fn, rewards):
        T, n = rewards.shape
        learned = reward_of_logits(t(logits_fn(np.asarray(stacks).reshape(T * n, 4, 64, 64))))
        learned = learned.numpy().reshape(T, n)
        return rewards + learned if keep_buffer else learned
    return answer


def _welch_like(half_width, centre_sign=1.0, verdict_flip=False):
    def answer(method, control, level=0.95):
        from ifo_kit.results.uncertainty import mean_and_stderr, t_quantile
        m, c = np.asarray(method, float), np.asarray(control, float)
        effect = centre_sign * (m.mean() - c.mean())
        half = half_width(m, c, level, mean_and_stderr, t_quantile)
        low, high = effect - half, effect + half
        verdict = "above" if low > 0 else "below" if high < 0 else "undecided"
        if verdict_flip:
            verdict = {"above": "below", "below": "above", "undecided": "above"}[verdict]
        return low, high, verdict
    return answer


def _pooled(m, c, level, mean_and_stderr, t_quantile):
    n_m, n_c = len(m), len(c)
    var = ((n_m - 1) * m.var(ddof=1) + (n_c - 1) * c.var(ddof=1)) / (n_m + n_c - 2)
    return t_quantile(level, n_m + n_c - 2) * np.sqrt(var * (1 / n_m + 1 / n_c))


def _z(m, c, level, mean_and_stderr, t_quantile):
    return 1.959964 * np.sqrt(mean_and_stderr(m)[1] ** 2 + mean_and_stderr(c)[1] ** 2)


def _std_not_stderr(m, c, level, mean_and_stderr, t_quantile):
    return t_quantile(level, len(m) + len(c) - 2) * np.sqrt(m.var(ddof=1) + c.var(ddof=1))


def _welch(m, c, level, mean_and_stderr, t_quantile):
    low, high, _ = solutions.survival_margin(m, c, level)
    return (high - low) / 2


#: at least two likely wrong answers per exercise, each a slip a student makes
WRONG_ANSWERS = {
    "01.clipped_surrogate": {
        "unclipped": lambda r, a, e: -(t(r) * t(a)).mean(),
        "max instead of min": _surrogate(torch.max),
        "the objective, not the loss": _surrogate(torch.min, sign=+1.0),
        "sum instead of mean": _surrogate(torch.min, reduce="sum"),
        "clip of the product": _surrogate(torch.min, clip_product=True),
    },
    "01.stderr": {
        "population std": lambda x: np.std(x) / np.sqrt(len(x)),
        "std, not of the mean": lambda x: np.std(x, ddof=1),
    },
    "01.episodes_needed": {
        "rounded down": lambda sigma, target: int((sigma / target) ** 2),
        "not a whole number": lambda sigma, target: (sigma / target) ** 2,
    },
    "02.frame_stacks": {
        "stacks that cross a reset": _stacks_crossing_resets,
        "newest frame first": _stacks_newest_first,
        "one stack per transition": _stacks_one_per_transition,
        "k ignored": _stacks_fixed_k,
        "float stacks": lambda f, s, k=4: solutions.frame_stacks(f, s, k).astype(float),
    },
    "03.disc_loss": {
        "classes swapped": lambda li, le: solutions.disc_loss(le, li),
        "log D instead of -log D": lambda li, le: -solutions.disc_loss(li, le),
        "naive log(sigmoid)": lambda li, le: -(torch.log(torch.sigmoid(t(li))).mean()
                                               + torch.log(1 - torch.sigmoid(t(le))).mean()),
        "one mean over both classes": lambda li, le: torch.cat(
            [F.softplus(-t(li)), F.softplus(t(le))]).mean(),
        "sums over stacks": lambda li, le: F.softplus(-t(li)).sum() + F.softplus(t(le)).sum(),
    },
    "03.reward_from_logits": {
        "naive -log(sigmoid)": lambda logits: -torch.log(torch.sigmoid(t(logits))),
        "log D": lambda logits: -F.softplus(-t(logits)),
        "the wrong class": lambda logits: F.softplus(t(logits)),
    },
    "03.reward_if_expert_is_one": {
        "old convention": lambda flipped: F.softplus(-t(flipped)),
        "the logit itself": lambda flipped: t(flipped),
    },
    "04.relabel": {
        "bootstrap overwritten": _relabel_with(lambda l: F.softplus(-l), keep_buffer=False),
        "D, not -log D": _relabel_with(torch.sigmoid),
        "log D": _relabel_with(lambda l: -F.softplus(-l)),
        "stacks flattened env-major": _relabel_env_major,
        "not reshaped": lambda s, fn, r: F.softplus(-t(fn(np.asarray(s).reshape(-1, 4, 64, 64))))
        .numpy(),
    },
    "05.survival_margin": {
        "pooled variance": _welch_like(_pooled),
        "normal quantile": _welch_like(_z),
        "std, not stderr": _welch_like(_std_not_stderr),
        "control minus method": _welch_like(_welch, centre_sign=-1.0),
        "verdict not from the interval": _welch_like(_welch, verdict_flip=True),
    },
    "06.reward_margin": {
        "returns per episode": lambda e, i: np.mean([r.sum() for r in e]) - np.mean(
            [r.sum() for r in i]),
        "episodes weigh the same": lambda e, i: np.mean([r.mean() for r in e]) - np.mean(
            [r.mean() for r in i]),
        "random minus perfect": lambda e, i: -solutions.reward_margin(e, i),
    },
    "06.viewpoint_fields": {
        "with the colour": {"distance", "elevation", "azimuth", "robot_rgb"},
        "without lookat": {"track_body", "distance", "elevation", "azimuth"},
    },
}

WRONG_CASES = [(key, name) for key in sorted(WRONG_ANSWERS) for name in WRONG_ANSWERS[key]]


@pytest.fixture(autouse=True)
def solutions_off(monkeypatch):
    monkeypatch.delenv(exercises.SOLUTIONS_ENV, raising=False)


# ----------------------------------------------------------- what feedback must not show

def _solution_source_lines(key):
    """The expressions of the reference solution (not docstrings, defs or imports)."""
    reference = SOLUTIONS[key]
    if not callable(reference):
        return []
    body = inspect.getsource(reference).split('"""')[-1] if '"""' in inspect.getsource(
        reference) else inspect.getsource(reference)
    lines = []
    for line in body.splitlines():
        line = line.strip()
        if len(line) >= 8 and not line.startswith(("def ", "import ", "from ", "#")):
            lines.append(line.split("  #")[0].strip())
    return lines


#: fragments of the answers that no message may print
ANSWER_FRAGMENTS = ("softplus", "logaddexp", "log1p", "np.minimum", "torch.min(", "clamp(",
                    "3 * dt", "3*dt", "ddof=1", "concatenate", "(1 - gamma", "1 - gamma **")


def _expected_numbers(expected):
    if expected is None or isinstance(expected, (str, set, frozenset)):
        return []
    try:
        values = np.asarray(expected, dtype=float).ravel()
    except (TypeError, ValueError):
        return []
    return [float(v) for v in values[:200]
            if np.isfinite(v) and abs(v - round(v)) > 1e-3]


def _printed_forms(value):
    forms = {repr(value), f"{value:.6g}", f"{value:.5g}", f"{value:.4g}", f"{value:.3g}"}
    forms |= {f"{value:.{d}f}" for d in (2, 3, 4, 5, 6)}
    return {f for f in forms if len(f.lstrip("-")) >= 4}   # "0.5"-sized forms are inputs


def assert_gives_nothing_away(key, message, expected=None):
    for line in _solution_source_lines(key):
        assert line not in message, (key, line, message)
    for fragment in ANSWER_FRAGMENTS:
        assert fragment not in message, (key, fragment, message)
    for value in _expected_numbers(expected):
        for form in _printed_forms(value):
            assert not re.search(rf"(?<![\d.]){re.escape(form)}(?!\d)", message), \
                (key, form, message)


# --------------------------------------------------------------------------------- tests

def test_every_exercise_has_a_solution_and_two_wrong_answers():
    assert set(EXERCISES) == set(SOLUTIONS) == set(WRONG_ANSWERS)
    assert all(len(wrong) >= 2 for wrong in WRONG_ANSWERS.values())


def test_the_exercise_keys_the_lessons_use_exist():
    for key in ("01.clipped_surrogate", "02.frame_stacks", "03.disc_loss",
                "03.reward_from_logits", "04.relabel", "05.survival_margin",
                "06.reward_margin"):
        assert key in EXERCISES, key


@pytest.mark.parametrize("key", sorted(EXERCISES))
def test_check_accepts_the_reference_solution_and_returns_it(key, capsys):
    assert check(key, SOLUTIONS[key], **CONTEXT.get(key, {})) is SOLUTIONS[key]
    out = capsys.readouterr().out
    assert out.startswith(f"Exercise {key}: correct")
    assert_gives_nothing_away(key, out)


@pytest.mark.parametrize("key", sorted(EXERCISES))
def test_an_unfilled_stub_is_not_done_and_the_lesson_goes_on_with_the_reference(key, capsys):
    answer = ... if key in VALUE_ANSWERS else stub
    assert check(key, answer, **CONTEXT.get(key, {})) is SOLUTIONS[key]
    out = capsys.readouterr().out
    assert f"Exercise {key} is not done yet" in out and "reference solution" in out
    assert "Replace the stub" in out
    assert_gives_nothing_away(key, out)


@pytest.mark.parametrize("key,name", WRONG_CASES)
def test_a_likely_wrong_answer_is_rejected_without_giving_the_answer_away(key, name):
    with pytest.raises(WrongAnswer) as error:
        check(key, WRONG_ANSWERS[key][name], **CONTEXT.get(key, {}))
    message = str(error.value)
    assert len(message) > 30, message
    assert_gives_nothing_away(key, message, error.value.expected)


#: wrong answers whose feedback must name the slip (a phrase of the message)
NAMED_SLIPS = {
    ("01.clipped_surrogate", "the objective, not the loss"): "sign of your loss is wrong",
    ("01.clipped_surrogate", "unclipped"): "1 + eps",
    ("01.clipped_surrogate", "sum instead of mean"): "two copies",
    ("02.frame_stacks", "stacks that cross a reset"): "never crosses an episode start",
    ("02.frame_stacks", "newest frame first"): "time order",
    ("02.frame_stacks", "one stack per transition"): "one stack per frame",
    ("03.disc_loss", "classes swapped"): "swapped",
    ("03.disc_loss", "log D instead of -log D"): "below 0",
    ("03.disc_loss", "naive log(sigmoid)"): "without forming D",
    ("03.disc_loss", "one mean over both classes"): "its own class",
    ("03.reward_from_logits", "naive -log(sigmoid)"): "not finite",
    ("03.reward_from_logits", "log D"): "negative",
    ("04.relabel", "bootstrap overwritten"): "bootstrap",
    ("04.relabel", "D, not -log D"): "probability",
    ("04.relabel", "stacks flattened env-major"): "wrong places",
    ("05.survival_margin", "pooled variance"): "pools",
    ("05.survival_margin", "control minus method"): "mean(control) - mean(method)",
    ("05.survival_margin", "verdict not from the interval"): "follow from the interval",
    ("06.reward_margin", "returns per episode"): "per step",
    ("06.reward_margin", "episodes weigh the same"): "over stacks",
    ("06.reward_margin", "random minus perfect"): "sign",
}


@pytest.mark.parametrize("case", sorted(NAMED_SLIPS))
def test_feedback_names_what_is_wrong(case):
    key, name = case
    with pytest.raises(WrongAnswer, match=re.escape(NAMED_SLIPS[case])):
        check(key, WRONG_ANSWERS[key][name], **CONTEXT.get(key, {}))


def test_feedback_shows_the_input_that_differs():
    with pytest.raises(WrongAnswer, match=r"ratio 1\.5, advantage \+1\.0, clip_eps 0\.2"):
        check("01.clipped_surrogate", WRONG_ANSWERS["01.clipped_surrogate"]["unclipped"])
    with pytest.raises(WrongAnswer, match=r"expert logits \[100\.0\]"):
        check("03.disc_loss", WRONG_ANSWERS["03.disc_loss"]["naive log(sigmoid)"])


def test_a_function_without_return_is_a_wrong_answer():
    def empty(returns):
        ...
    with pytest.raises(WrongAnswer, match="returned None"):
        check("01.stderr", empty)


def test_the_answer_is_returned_for_use_in_the_lesson(capsys):
    def my_frame_stacks(frames, episode_starts, k=4):
        return solutions.frame_stacks(frames, episode_starts, k)
    frame_stacks = check("02.frame_stacks", my_frame_stacks)
    assert frame_stacks is my_frame_stacks


def test_solutions_env_makes_check_test_and_return_the_reference(monkeypatch, capsys):
    monkeypatch.setenv(exercises.SOLUTIONS_ENV, "1")
    wrong = WRONG_ANSWERS["03.disc_loss"]["classes swapped"]
    assert check("03.disc_loss", wrong) is SOLUTIONS["03.disc_loss"]
    assert check("01.stderr", stub) is SOLUTIONS["01.stderr"]
    assert "reference solution was checked" in capsys.readouterr().out


def test_unknown_exercise_is_a_key_error():
    with pytest.raises(KeyError):
        check("99.nothing", stub)


def test_the_checks_compare_with_the_kits_code():
    from ifo_kit.discriminator import discriminator_loss, reward_from_logits
    from ifo_kit.exercises import checks
    from ifo_kit.results import compare_means

    # the surrogate is SB3's own PPO update, the loss and the reward the discriminator's
    ratio, advantage = np.array([1.5, 0.5, 1.1]), np.array([1.0, 1.0, -2.0])
    assert checks.ppo_policy_loss(ratio, advantage, 0.2) == pytest.approx(
        float(solutions.clipped_surrogate(ratio, advantage, 0.2)), rel=1e-5)
    li, le = torch.tensor([0.3, 2.0]), torch.tensor([-1.0, 4.0, 0.0])
    assert checks.kit_disc_loss(li, le) == pytest.approx(float(discriminator_loss(le, li)))
    assert torch.allclose(solutions.reward_from_logits(li), reward_from_logits(li))
    # the stream stacks cut from the kit's frame_stacks of each episode
    frames = np.arange(7, dtype=np.uint8)[:, None, None] * np.ones((1, 64, 64), np.uint8)
    starts = np.array([1, 0, 0, 1, 0, 0, 0], bool)
    stacks = checks.kit_stream_stacks(frames, starts)[:, :, 0, 0]
    assert stacks.tolist() == [[0, 0, 0, 0], [0, 0, 0, 1], [0, 0, 1, 2],
                               [3, 3, 3, 3], [3, 3, 3, 4], [3, 3, 4, 5], [3, 4, 5, 6]]
    # the relabel step is the callback's: a truncation's bootstrap survives it
    model = checks._spread_discriminator()
    rng = np.random.default_rng(0)
    stacks, bootstrap = checks._rollout_case(rng, 4, 2)
    relabelled = checks.kit_relabel(stacks, model, bootstrap)
    learned = model.reward(stacks.reshape(-1, 4, 64, 64)).reshape(4, 2)
    assert np.allclose(relabelled, bootstrap + learned, atol=1e-5)
    assert learned.std() > 1.0   # spread logits: misplaced rewards are told apart
    # the Welch interval agrees with the kit's compare_means at its level
    method, control = [0.45, 0.7, 0.2], [0.29, 0.3, 0.28, 0.31]
    effect = compare_means(method, control, "x")
    low, high, verdict = solutions.survival_margin(method, control)
    assert (low, high) == pytest.approx((effect.ci_low, effect.ci_high))
    assert verdict == {"win": "above", "loss": "below"}.get(effect.outcome, "undecided")


def test_reveal_prints_guess_beside_measurement(capsys):
    exercises.reveal(0.5, 0.875, "accuracy")
    exercises.reveal(None, 0.875, "accuracy")
    out = capsys.readouterr().out
    assert "you guessed 0.5, measured 0.875" in out and "No guess written" in out
