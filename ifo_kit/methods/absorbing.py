"""Absorbing states for ``proprio-sac``'s terminal transitions (DAC, Kostrikov et al. 2019).

Where an episode ends because the agent failed (a fall, not the time limit), SAC's
target ``y = r_t`` says that ending is worth exactly nothing more, which a reward of
fixed sign turns into a bias (a positive reward pays surviving, a negative one pays
falling). DAC instead sends the episode into an absorbing state x_abs that loops on
itself, with its own reward r_abs, the discriminator's pay for "the episode is over".
Its value is r_abs / (1 - gamma), so a terminal transition's target becomes::

    y_t = r_t + gamma * r_abs / (1 - gamma)          (terminal; not a time limit;
                                                      the converged value, see below)
    y_t = r_t + gamma * (min_i Q'_i(s', a') - alpha log pi(a'|s'))   (otherwise)

**What D pays x_abs.** x_abs is one point, so the D that minimises D's loss there is
known in closed form (for the balanced loss of
:func:`ifo_kit.discriminator.discriminator_loss`)::

    D*(x_abs) = P(imitator | x_abs) = p_i / (p_i + p_e)
    p_i = terminations / transitions of the imitator (the whole replay buffer)
    p_e = demos that ended before their time limit / expert stacks

and r_abs is D's reward at that logit, log(p_i / p_e), held inside the range D pays
the real stacks of its latest window and of the expert: ending an episode is never
worth more than D's best real stack, nor less than its worst
(:func:`absorbing_reward_at_optimum`). With an expert that never fails (p_e = 0) and an
imitator that does, r_abs is D's smallest pay of a real stack: falling is never paid
more than the worst state, whatever the reward's sign. Under the paper's
``-log D >= 0`` that removes no survival bonus (ending still stops a positive pay, as
under PPO); under the sign-neutral ``-logit`` it makes ending the worst outcome.

Why the closed form: DAC *learns* D's output on x_abs, and a CNN given x_abs as four
black frames barely can. Its output on an all-zero input moves only through the
network's biases, by at most about the learning rate per Adam step, while x_abs is a
small share of each batch; a lagging r_abs can pay falling more than living. The closed
form has no such lag.

DAC learns Q(x_abs, .) with the critic, from zero like every other value. Using the
converged r_abs / (1 - gamma) from the first update instead would make ending look
far better than living while the critics' values are still near zero. The kit keeps the
absorbing value V_abs as one number, learned by the same fixed-point iteration as the
target critics, one step per SAC gradient step, starting at 0::

    V_abs <- (1 - tau) V_abs + tau (r_abs - alpha E[log pi] + gamma V_abs)
    y_t = r_t + gamma V_abs

**The entropy term has a sign too.** SAC's soft value charges every step lived
alpha log pi(a|s) (a cost, since the temperature is tuned until E[-log pi] = -dim(A),
i.e. E[log pi] = +3 on Hopper). DAC's absorbing state has a policy like any state, so
its soft value pays that cost too; leaving it out (V_abs = r_abs / (1 - gamma)) makes
ending an episode the way to stop paying it whenever that cost exceeds what D pays a
step. The kit estimates alpha E[log pi] at every D update from the current actor on the
latest window's states (:func:`entropy_cost`, ``RelabelledReplayBuffer.entropy_cost``)
under the option ``absorbing_entropy`` (off by default), so that ending compares r_abs
with r.

What was measured on the way (Hopper and InvertedPendulum runs of ``proprio-sac``, with
and without each of these choices) is in the report's implementation notes
(``docs/implementation_notes.md``, absorbing), with the commands.

The constant-reward control pays nothing after the episode ends (r_abs = 0): its
survival level is the constant paid while alive.
"""

from __future__ import annotations

import numpy as np
import torch

#: expert transitions whose pay (with the latest window's) bounds r_abs
ABSORBING_EXPERT_SAMPLE = 1024


def absorbing_reward_at_optimum(p_imitator: float, p_expert: float, real_rewards,
                                reward_form: str) -> float:
    """r_abs: D's reward for the absorbing state at D's optimum there, bounded by its pay
    of real stacks.

    Args:
        p_imitator: the fraction of the imitator's transitions that end in termination
            (each is followed by x_abs).
        p_expert: the same for the expert's stacks (demos that ended before the limit).
        real_rewards: D's rewards of real stacks (imitator's and expert's), any shape.
        reward_form: ``DiscriminatorConfig.reward_form`` of D.
    Returns:
        the reward at logit log(p_imitator / p_expert) (D = P(imitator)), clipped to
        [min, max] of ``real_rewards``: the minimum when only the imitator's episodes
        end, the maximum when only the expert's do.
    """
    from ifo_kit.discriminator import reward_from_logits

    real = np.asarray(real_rewards, dtype=np.float64)
    low, high = float(real.min()), float(real.max())
    if p_imitator > 0 and p_expert == 0:
        return low    # logit +inf: "certainly the imitator" pays least (both forms)
    if p_expert > 0 and p_imitator == 0:
        return high
    logit = np.log(p_imitator / p_expert) if p_imitator > 0 else 0.0  # neither: D can't tell
    pay = float(reward_from_logits(torch.tensor(logit, dtype=torch.float64), reward_form))
    return min(max(pay, low), high)


class AbsorbingReward:
    """() -> r_abs under the current D (:func:`absorbing_reward_at_optimum`), the
    buffer's ``absorbing_reward_fn``.

    Args:
        buffer: the run's replay buffer (a
            :class:`~ifo_kit.methods.frame_replay.RelabelledReplayBuffer`: its
            terminations give p_i; its latest ``window`` transitions and ``expert_batch``
            give D's range of pay).
        expert_batch: a sample of the expert's inputs of D, keyed as the buffer's
            ``batch`` (e.g. ``{"frame_stack": (N, 4, H, W) uint8}``).
        expert_terminated: the fraction p_e of the expert's transitions that end a demo
            before its time limit.
        reward_form: D's reward form.
        window: transitions of the latest D window whose pay bounds r_abs.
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
    """p_e: demos that ended before their time limit (terminated: e.g. the car reached the
    flag) per expert stack (one stack per transition)."""
    import gymnasium as gym

    limit = gym.spec(video.env_id).max_episode_steps
    k = video.frames_per_step
    terminated = sum(1 for v in video.videos if limit and (len(v) - 1) // k < limit)
    transitions = sum((len(v) - 1) // k for v in video.videos)
    return terminated / transitions if transitions else 0.0


def entropy_cost(model, observations: np.ndarray) -> float:
    """alpha E[log pi(a|s)] of SAC ``model``'s current actor and temperature, actions drawn
    from the policy at ``observations`` (N, obs_dim): what one step lived costs the soft
    value (> 0 once the policy is narrower than a unit-entropy one)."""
    with torch.no_grad():
        _, log_prob = model.actor.action_log_prob(
            torch.as_tensor(observations, dtype=torch.float32))
        alpha = (model.log_ent_coef.exp() if model.ent_coef_optimizer is not None
                 else model.ent_coef_tensor)
    return float(alpha.item() * log_prob.mean().item())
