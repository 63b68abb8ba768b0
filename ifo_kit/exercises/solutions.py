"""Reference solutions of the lesson exercises. Work on an exercise before reading this.

Each function takes what the lesson's stub takes; those given "arrays" accept numpy
arrays or torch tensors.
"""

from __future__ import annotations

import math

import numpy as np



def clipped_surrogate(ratio, advantage, clip_eps):
    """PPO's policy loss (minimised): -mean(min(rho A, clip(rho, 1-eps, 1+eps) A))."""
    import torch

    ratio, advantage = torch.as_tensor(ratio), torch.as_tensor(advantage)
    unclipped = ratio * advantage
    clipped = torch.clamp(ratio, 1 - clip_eps, 1 + clip_eps) * advantage
    return -torch.min(unclipped, clipped).mean()


def stderr(returns):
    returns = np.asarray(returns, dtype=float)
    return returns.std(ddof=1) / np.sqrt(len(returns))


def episodes_needed(sigma, target):
    n = math.ceil((sigma / target) ** 2)
    while n > 1 and sigma / math.sqrt(n - 1) <= target:   # guard against rounding up
        n -= 1
    return max(n, 1)



def frame_stacks(frames, episode_starts, k=4):
    """(N, k, H, W): row i = frames i-k+1 .. i, clamped at the first frame of i's episode."""
    frames = np.asarray(frames)
    starts = np.asarray(episode_starts, dtype=bool).copy()
    starts[0] = True
    rows = np.arange(len(frames))
    first = np.maximum.accumulate(np.where(starts, rows, 0))     # each row's episode start
    index = rows[:, None] + np.arange(1 - k, 1)[None, :]
    return frames[np.maximum(index, first[:, None])]



def disc_loss(logits_imitator, logits_expert):
    """-(E_imitator[log D] + E_expert[log(1 - D)]) with log D = -softplus(-l) and
    log(1 - D) = -softplus(l)."""
    import torch
    import torch.nn.functional as F

    logits_imitator = torch.as_tensor(logits_imitator)
    logits_expert = torch.as_tensor(logits_expert)
    return F.softplus(-logits_imitator).mean() + F.softplus(logits_expert).mean()


def reward_from_logits(logits):
    import torch

    return torch.nn.functional.softplus(-torch.as_tensor(logits))


def reward_if_expert_is_one(flipped_logits):
    import torch

    return torch.nn.functional.softplus(torch.as_tensor(flipped_logits))



def relabel(frame_stacks, discriminator_logits_fn, buffer_rewards):
    """The rollout's rewards after the relabel step: buffer (bootstrap) + (-log D)."""
    import torch

    T, n_envs = np.shape(buffer_rewards)
    stacks = np.asarray(frame_stacks).reshape(T * n_envs, *np.shape(frame_stacks)[2:])
    logits = torch.as_tensor(discriminator_logits_fn(stacks))
    learned = torch.nn.functional.softplus(-logits).numpy().reshape(T, n_envs)
    return np.asarray(buffer_rewards) + learned



def survival_margin(method_scores, control_scores, level=0.95):
    """Welch interval of mean(method) - mean(control); verdict from whether it holds 0."""
    from ifo_kit.results.uncertainty import mean_and_stderr, t_quantile

    mean_m, se_m, n_m = mean_and_stderr(method_scores)
    mean_c, se_c, n_c = mean_and_stderr(control_scores)
    var_m, var_c = se_m ** 2, se_c ** 2
    df = (var_m + var_c) ** 2 / (var_m ** 2 / (n_m - 1) + var_c ** 2 / (n_c - 1))
    half = t_quantile(level, df) * math.sqrt(var_m + var_c)
    low, high = mean_m - mean_c - half, mean_m - mean_c + half
    verdict = "above" if low > 0 else "below" if high < 0 else "undecided"
    return low, high, verdict



def reward_margin(reward_expert, reward_imitator):
    """Mean reward per stack of the perfect imitator minus that of the random policy."""
    per_stack = [np.concatenate([np.ravel(np.asarray(r, dtype=float)) for r in side])
                 for side in (reward_expert, reward_imitator)]
    return float(per_stack[0].mean() - per_stack[1].mean())


SOLUTIONS = {
    "01.clipped_surrogate": clipped_surrogate,
    "01.stderr": stderr,
    "01.episodes_needed": episodes_needed,
    "02.frame_stacks": frame_stacks,
    "03.disc_loss": disc_loss,
    "03.reward_from_logits": reward_from_logits,
    "03.reward_if_expert_is_one": reward_if_expert_is_one,
    "04.relabel": relabel,
    "05.survival_margin": survival_margin,
    "06.reward_margin": reward_margin,
    "06.viewpoint_fields": {"track_body", "lookat", "distance", "elevation", "azimuth"},
}
