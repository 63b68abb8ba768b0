"""The tests behind each exercise. Every test uses its own inputs, so it is checked
without executing a notebook; each rejects the stub, a function returning 0, and the
likeliest wrong answer named in its comment."""

from __future__ import annotations

import numpy as np

from ifo_kit.exercises import WrongAnswer, exercise, expect_close


def _as_numpy(value) -> np.ndarray:
    """A torch tensor, array or number as a float64 array (None stays None)."""
    if value is None:
        return None
    if hasattr(value, "detach"):
        value = value.detach().cpu().numpy()
    return np.asarray(value, dtype=float)


# ----------------------------------------------------------------------------- notebook 01

@exercise("01.normalized_score", "write (R - R_random) / (R_expert - R_random).")
def _normalized_score(fn) -> str:
    from ifo_kit.evaluation import normalized_score

    rng = np.random.default_rng(0)
    for _ in range(100):
        r_random, gap, R = rng.normal(scale=50), rng.uniform(0.1, 5000), rng.normal(scale=3000)
        expected = normalized_score("any", R, expert_return=r_random + gap, random_return=r_random)
        expect_close(fn(R, r_random + gap, r_random), expected,
                     f"score of R={R:.1f} with R_expert={r_random + gap:.1f}, R_random={r_random:.1f}")
    return "expert -> 1.0, random -> 0.0, and everything in between."


@exercise("01.stderr", "return the standard error of the mean of `returns`.")
def _stderr(fn) -> str:
    # A population std (ddof=0) is the likeliest slip: it is sqrt((n-1)/n) too small.
    cases = [np.array([1.0, 2.0, 3.0, 4.0, 5.0]), np.array([10.0, 30.0]),
             np.random.default_rng(1).normal(1000, 177, size=20)]
    for returns in cases:
        expected = returns.std(ddof=1) / np.sqrt(len(returns))
        expect_close(_as_numpy(fn(returns)), expected, f"stderr of {np.round(returns[:5], 1).tolist()}...")
    return "sample std (ddof=1) over sqrt(n)."


@exercise("01.episodes_needed", "return the fewest episodes n with sigma / sqrt(n) <= target.")
def _episodes_needed(fn) -> str:
    for sigma, target in [(177.0, 20.0), (1955.0, 100.0), (1.0, 1.0), (30.0, 1.0), (0.5, 2.0)]:
        n = fn(sigma, target)
        if n is None or int(n) != n or n < 1:
            raise WrongAnswer(f"sigma={sigma}, target={target}: expected a whole number >= 1, got {n!r}")
        n = int(n)
        too_many = n > 1 and sigma / np.sqrt(n - 1) <= target
        if sigma / np.sqrt(n) > target or too_many:
            expected = int(np.ceil((sigma / target) ** 2 - 1e-9))
            raise WrongAnswer(f"sigma={sigma}, target={target}: expected {expected} episodes, got {n}")
    return "n = ceil((sigma / target)^2): halving the error bar costs four times the episodes."


# ----------------------------------------------------------------------------- notebook 02

@exercise("02.stack_indices", "return the (T, 4) table of frame indices of x_0..x_{T-1}.")
def _stack_indices(fn) -> str:
    from ifo_kit.envs import frame_stacks

    for T in (1, 2, 5, 8):
        frames = np.arange(T + 1)[:, None, None] * np.ones((T + 1, 1, 1), dtype=np.uint8)
        expected = frame_stacks(frames)[:, :, 0, 0]
        got = fn(T)
        if got is None or np.shape(got) != expected.shape or not np.array_equal(got, expected):
            raise WrongAnswer(f"T={T}: expected\n{expected}\ngot\n{got}")
    return "indices below 0 clamp to the reset frame; a stack never looks past o_T."


@exercise("02.stack_span_seconds", "return how many seconds pass from o_{t-2} to o_{t+1}.")
def _stack_span(fn) -> str:
    # 4 * dt is the likeliest slip: four frames span three intervals.
    for dt in (0.04, 0.05, 0.008, 1 / 30):
        expect_close(_as_numpy(fn(dt)), 3 * dt, f"span of a stack at dt={dt:.4f} s")
    return "three control intervals: 0.12 s on InvertedPendulum, 0.15 s on HalfCheetah, 0.024 s on Hopper."


# ----------------------------------------------------------------------------- notebook 03

@exercise("03.reward_from_logits", "return -log D from the logits without forming D.")
def _reward_from_logits(fn) -> str:
    import torch

    logits = torch.cat([torch.linspace(-30.0, 30.0, 61), torch.tensor([-1000.0, 1000.0])])
    got = _as_numpy(fn(logits.clone()))
    if got is None or not np.isfinite(got).all():
        shown = None if got is None else got[-2:].tolist()
        raise WrongAnswer(f"expected finite rewards for logits of -1000 and 1000, got {shown}: "
                          f"log(sigmoid(l)) overflows once sigmoid rounds to 0")
    expected = np.logaddexp(0.0, -logits.double().numpy())   # -log sigmoid(l), in float64
    expect_close(got, expected, "-log D for logits -30..30, -1000, 1000", rtol=1e-5, atol=1e-5)
    return "softplus(-logit) never forms sigmoid, so it never takes log(0)."


@exercise("03.reward_if_expert_is_one", "return the imitator's reward from a D trained with "
          "expert = 1 labels.")
def _reward_if_expert_is_one(fn) -> str:
    import torch

    # softplus(-flipped) is the likeliest slip: it keeps the old sign convention.
    logits = torch.linspace(-8.0, 8.0, 33)
    flipped = -logits                      # the swapped-label network learns -logit
    expected = np.logaddexp(0.0, -logits.double().numpy())
    expect_close(_as_numpy(fn(flipped.clone())), expected,
                 "reward from the flipped logits", rtol=1e-5, atol=1e-5)
    return "the reward is the same function of the stack whichever label the expert gets."


# ----------------------------------------------------------------------------- notebook 04

@exercise("04.relabel", "return what goes back into the rollout buffer's reward column.")
def _relabel(fn) -> str:
    # Writing `learned` alone is the likeliest slip: it drops the time-limit bootstrap.
    bootstrap = np.array([0.0, 0.0, 0.99 * 3.2, 0.0])
    learned = np.array([0.7, 0.6, 0.9, 0.8])
    expect_close(_as_numpy(fn(bootstrap.copy(), learned.copy())), bootstrap + learned,
                 "relabelled rewards with a truncation at t=2")
    no_truncation = np.zeros(3)
    expect_close(_as_numpy(fn(no_truncation, np.array([0.1, 0.2, 0.3]))), [0.1, 0.2, 0.3],
                 "relabelled rewards without a truncation")
    return "the learned reward is added to gamma * V(s_T), not written over it."


@exercise("04.survival_return", "return sum_{k<T} gamma^k c.")
def _survival_return(fn) -> str:
    for c, gamma, T in [(0.7, 0.999, 10), (0.7, 0.999, 1000), (1.0, 0.99, 1), (0.3, 0.9, 50)]:
        expected = sum(c * gamma ** k for k in range(T))
        expect_close(_as_numpy(fn(c, gamma, T)), expected, f"c={c}, gamma={gamma}, T={T}", rtol=1e-6)
    values = [round(float(fn(0.7, 0.999, T)), 1) for T in (10, 100, 1000)]
    return f"c=0.7, gamma=0.999: T=10, 100, 1000 give {values}; longer episodes pay more."


# ----------------------------------------------------------------------------- notebook 05

@exercise("05.iqm", "return the mean of the middle 50% of `scores` (len divisible by 4).")
def _iqm(fn) -> str:
    from ifo_kit.results import iqm

    rng = np.random.default_rng(2)
    cases = [[0.1, 0.9, 1.0, 1.0, 1.0, 1.0, 0.95, 0.0], [0.0, 1.0, 2.0, 100.0]]
    cases += [rng.uniform(size=n).tolist() for n in (4, 12, 40)]
    for scores in cases:
        expect_close(_as_numpy(fn(list(scores))), iqm(scores), f"IQM of {np.round(scores[:8], 2).tolist()}")
    return "the top and bottom quarters are dropped, so one outlier run moves it little."


@exercise("05.video_only_policies", "give the set of methods whose policy reads only pixels.")
def _video_only_policies(answer, declared: dict) -> str:
    expected = {method for method, observation in declared.items() if observation == "pixels"}
    if not isinstance(answer, (set, frozenset)) or set(answer) != expected:
        raise WrongAnswer(f"expected the set {sorted(expected)}, got {answer!r}; "
                          f"what each policy reads: {declared}")
    return f"{sorted(expected)} read pixels; the paper's method reads proprioception."


# ----------------------------------------------------------------------------- notebook 06

@exercise("06.reward_margin", "given D's logits (high = imitator) on the perfect imitator's "
          "stacks and on the random policy's, return mean(-log D) of the first minus that "
          "of the second.")
def _reward_margin(fn) -> str:
    import torch

    from ifo_kit.discriminator import reward_from_logits

    rng = np.random.default_rng(6)
    for perfect, random in [(rng.normal(-3, 1, 50), rng.normal(3, 1, 80)),
                            (rng.normal(2, 1, 20), rng.normal(2, 1, 30)),
                            (np.array([-40.0, 0.0]), np.array([40.0]))]:
        expected = (reward_from_logits(torch.as_tensor(perfect)).mean()
                    - reward_from_logits(torch.as_tensor(random)).mean()).item()
        expect_close(_as_numpy(fn(perfect, random)), expected,
                     f"margin for logits {np.round(perfect[:3], 2).tolist()}... vs "
                     f"{np.round(random[:3], 2).tolist()}...", rtol=1e-5)
    return ("a D that calls both videos 'imitator' alike gives a margin near 0: "
            "PPO then has nothing to climb.")


@exercise("06.viewpoint_fields", "give the set of CameraSpec fields that move the camera "
          "(not the robot's appearance).")
def _viewpoint_fields(answer) -> str:
    import dataclasses

    from ifo_kit.domains import CameraSpec

    expected = {f.name for f in dataclasses.fields(CameraSpec)} - {"robot_rgb"}
    if not isinstance(answer, (set, frozenset)) or set(answer) != expected:
        raise WrongAnswer(f"expected the set {sorted(expected)}, got {answer!r}")
    return "robot_rgb changes what is filmed, the other fields where it is filmed from."
