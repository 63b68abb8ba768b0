"""Absorbing states for ``proprio-sac``'s terminal transitions (DAC, Kostrikov et al. 2019).

Where an episode ends on failure (not the time limit), SAC's target ``y = r_t`` turns a
reward of fixed sign into a bias; DAC sends the episode into an absorbing state x_abs
that loops on itself with its own reward r_abs. x_abs is one point, so D's optimum there
is known in closed form (for the balanced loss of ``discriminator_loss``)::

    D*(x_abs) = p_i / (p_i + p_e)     p_i = imitator terminations / transitions (replay)
                                      p_e = demos ended before their limit / expert stacks
    r_abs = reward at logit log(p_i / p_e), clipped to D's pay of real stacks

(:func:`absorbing_reward_at_optimum`; an expert that never fails makes r_abs D's smallest
real pay). The absorbing value is one number learned like the target critics, one step
per SAC gradient step, from 0, with the entropy cost under ``absorbing_entropy``::

    V_abs <- (1 - tau) V_abs + tau (r_abs - alpha E[log pi] + gamma V_abs)
    y_t   =  r_t + gamma V_abs                                       (terminal)

The constant-reward control pays nothing after the end (r_abs = 0). Why the closed form,
the learned V_abs and the entropy term: ``docs/implementation_notes.md`` (absorbing).
"""

from __future__ import annotations

import numpy as np
import torch

#: expert transitions whose pay (with the latest window's) bounds r_abs
ABSORBING_EXPERT_SAMPLE = 1024


def absorbing_reward_at_optimum(p_imitator: float, p_expert: float, real_rewards,
                                reward_form: str) -> float:
    """r_abs: D's reward for the absorbing state at D's optimum there.

    Args:
        p_imitator: the fraction of the imitator's transitions that end in termination.
        p_expert: the same for the expert's stacks.
        real_rewards: D's rewards of real stacks (imitator's and expert's), any shape.
        reward_form: ``DiscriminatorConfig.reward_form`` of D.
    Returns:
        the reward at D's optimal output, logit log(p_imitator / p_expert) (least
        squares, ``reward_form="amp"``: (p_imitator - p_expert) / (p_imitator + p_expert)),
        clipped to [min, max] of
        ``real_rewards`` (the minimum when only the imitator's episodes end, the maximum
        when only the expert's do).
    """
    from ifo_kit.discriminator import reward_from_logits

    real = np.asarray(real_rewards, dtype=np.float64)
    low, high = float(real.min()), float(real.max())
    if p_imitator > 0 and p_expert == 0:
        return low    # logit +inf pays least (both forms)
    if p_expert > 0 and p_imitator == 0:
        return high
    if reward_form == "amp":  # least squares (+1 expert, -1 imitator): output -d* at the optimum
        logit = (p_imitator - p_expert) / (p_imitator + p_expert) if p_imitator > 0 else 0.0
    else:
        logit = np.log(p_imitator / p_expert) if p_imitator > 0 else 0.0  # neither: D can't tell
    pay = float(reward_from_logits(torch.tensor(logit, dtype=torch.float64), reward_form))
    return min(max(pay, low), high)


class AbsorbingReward:
    """() -> r_abs under the current D (:func:`absorbing_reward_at_optimum`), the
    buffer's ``absorbing_reward_fn``.

    Args:
        buffer: the run's ``frame_replay.RelabelledReplayBuffer`` (terminations give p_i;
            its latest ``window`` transitions and ``expert_batch`` D's range of pay).
        expert_batch: a sample of the expert's inputs of D, keyed as the buffer's batch.
        expert_terminated: p_e.
    """

    def __init__(self, buffer, expert_batch: dict, expert_terminated: float,
                 reward_form: str, window: int):
        self.buffer, self.expert_batch = buffer, expert_batch
        self.p_expert, self.reward_form, self.window = float(expert_terminated), reward_form, window

    def p_imitator(self) -> float:
        size = self.buffer.size()
        return float(self.buffer.terminal(np.arange(size)).mean()) if size else 0.0

    def __call__(self) -> float:
        latest = self.buffer.batch(self.buffer.latest(self.window))
        real = np.concatenate([self.buffer.reward_fn(latest),
                               self.buffer.reward_fn(self.expert_batch)])
        return absorbing_reward_at_optimum(self.p_imitator(), self.p_expert, real,
                                           self.reward_form)


def expert_termination_rate(video) -> float:
    """p_e: demos that ended before their time limit per expert stack."""
    import gymnasium as gym

    limit = gym.spec(video.env_id).max_episode_steps
    k = video.frames_per_step
    terminated = sum(1 for v in video.videos if limit and (len(v) - 1) // k < limit)
    transitions = sum((len(v) - 1) // k for v in video.videos)
    return terminated / transitions if transitions else 0.0


def entropy_cost(model, observations: np.ndarray) -> float:
    """alpha E[log pi(a|s)] of SAC ``model``'s current actor at ``observations`` (N,
    obs_dim): what one step lived costs the soft value."""
    with torch.no_grad():
        _, log_prob = model.actor.action_log_prob(
            torch.as_tensor(observations, dtype=torch.float32))
        alpha = (model.log_ent_coef.exp() if model.ent_coef_optimizer is not None
                 else model.ent_coef_tensor)
    return float(alpha.item() * log_prob.mean().item())
