"""Reference solutions of the lesson exercises. Work on an exercise before reading this."""

from __future__ import annotations

import math

import numpy as np


def normalized_score(R, R_expert, R_random):
    return (R - R_random) / (R_expert - R_random)


def stderr(returns):
    returns = np.asarray(returns, dtype=float)
    return returns.std(ddof=1) / np.sqrt(len(returns))


def episodes_needed(sigma, target):
    n = math.ceil((sigma / target) ** 2)
    while n > 1 and sigma / math.sqrt(n - 1) <= target:   # guard against rounding up
        n -= 1
    return max(n, 1)


def stack_indices(T):
    return np.array([[max(t + k, 0) for k in (-2, -1, 0, 1)] for t in range(T)])


def stack_span_seconds(dt):
    return 3 * dt


def reward_from_logits(logits):
    import torch

    return torch.nn.functional.softplus(-logits)


def reward_if_expert_is_one(flipped_logits):
    import torch

    return torch.nn.functional.softplus(flipped_logits)


def relabel(buffer_rewards, learned):
    return buffer_rewards + learned


def survival_return(c, gamma, T):
    return c * (1 - gamma ** T) / (1 - gamma)


def iqm(scores):
    ordered = sorted(scores)
    quarter = len(ordered) // 4
    middle = ordered[quarter:len(ordered) - quarter]
    return sum(middle) / len(middle)


def reward_margin(perfect_logits, random_logits):
    def neg_log_d(logits):  # -log D = -log sigmoid(logit) = softplus(-logit)
        return np.logaddexp(0.0, -np.asarray(logits, dtype=float))
    return neg_log_d(perfect_logits).mean() - neg_log_d(random_logits).mean()


SOLUTIONS = {
    "01.normalized_score": normalized_score,
    "01.stderr": stderr,
    "01.episodes_needed": episodes_needed,
    "02.stack_indices": stack_indices,
    "02.stack_span_seconds": stack_span_seconds,
    "03.reward_from_logits": reward_from_logits,
    "03.reward_if_expert_is_one": reward_if_expert_is_one,
    "04.relabel": relabel,
    "04.survival_return": survival_return,
    "05.iqm": iqm,
    "05.video_only_policies": {"gaifo", "bco", "tcn"},
    "06.reward_margin": reward_margin,
    "06.viewpoint_fields": {"track_body", "lookat", "distance", "elevation", "azimuth"},
}
