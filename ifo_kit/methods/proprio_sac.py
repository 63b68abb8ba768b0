"""proprio-sac: the paper's policy and discriminator, trained off-policy with SAC.

The paper's method (``proprio``) pays an MLP policy over proprioception with a video
discriminator's reward and trains it with PPO, which uses each transition for one
update and discards it. Soft Actor-Critic (Haarnoja et al. 2018, Stable-Baselines3's
``SAC``) keeps every transition in a replay buffer and learns from it many times: the
field's way to imitate locomotion in fewer env steps (Discriminator-Actor-Critic, DAC,
Kostrikov et al. 2019). The policy still never sees a pixel; D never sees a state.

Three details make a video reward work off-policy:

1. **Frames, not stacks, in the replay** (:class:`FrameReplayBuffer`). Each transition
   keeps its newest frame o_{t+1} (64x64 uint8), its frame index t+1 and its episode's
   number; the first frame o_0 of an episode is kept once. Transition t's stack
   x_t = (o_{t-2}, o_{t-1}, o_t, o_{t+1}) is rebuilt from the frames of the three
   transitions before it in the same episode, clamped to o_0 as ``envs.frame_stacks``
   clamps: 4 KB per transition instead of 16 KB, and the same stacks the rollout saw.

2. **Rewards from the current D, at sample time.** A stored reward would be the D of the
   day the transition was collected; D keeps learning. Every minibatch is paid when it
   is drawn::

       r_t = -log D(x_t)                 (the paper's reward; ``disc.reward_form``)

   D changes only when it is updated (every ``disc_every`` env steps), so each slot's
   reward is computed once per D and reused for its later draws (``reward_cache``).

3. **Absorbing states for terminal transitions (DAC).** Where an episode ends because
   the agent failed (a fall, not the time limit), SAC's target ``y = r_t`` says that
   ending is worth exactly nothing more, which a reward of fixed sign turns into a bias
   (a positive reward pays surviving, a negative one pays falling). DAC instead sends
   the episode into an absorbing state x_abs that loops on itself, with its own reward
   r_abs, the discriminator's pay for "the episode is over". Its value is
   r_abs / (1 - gamma), so a terminal transition's target becomes::

       y_t = r_t + gamma * r_abs / (1 - gamma)          (terminal; not a time limit;
                                                         the converged value, see below)
       y_t = r_t + gamma * (min_i Q'_i(s', a') - alpha log pi(a'|s'))   (otherwise)

   **What D pays x_abs.** x_abs is one point, so the D that minimises D's loss there is
   known in closed form (for the balanced loss of :func:`discriminator_loss`)::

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

   Pitfall (measured): DAC *learns* D's output on x_abs, and a CNN given x_abs as four
   black frames could not. Its output on an all-zero input moves only through the
   network's biases, by at most about the learning rate per Adam step, while x_abs was
   under 1% of each batch. On Hopper at 100k steps D's r_abs stayed at 0.19-0.73, above
   the mean pay of the imitator's own stacks in 93 of 95 D updates: falling paid more
   than living, and over the second half of training episodes lasted 107-174 steps.
   The closed form has no such lag.

   DAC learns Q(x_abs, .) with the critic, from zero like every other value. Using the
   converged r_abs / (1 - gamma) from the first update instead would make ending look
   far better than living while the critics' values are still near zero (measured:
   InvertedPendulum imitators then learned to fall at once). The kit keeps the
   absorbing value V_abs as one number, learned by the same fixed-point iteration as the
   target critics, one step per SAC gradient step, starting at 0::

       V_abs <- (1 - tau) V_abs + tau (r_abs - alpha E[log pi] + gamma V_abs)
       y_t = r_t + gamma V_abs

   **The entropy term has a sign too.** SAC's soft value charges every step lived
   alpha log pi(a|s) (a cost, since the temperature is tuned until E[-log pi] = -dim(A),
   i.e. E[log pi] = +3 on Hopper). DAC's absorbing state has a policy like any state, so
   its soft value pays that cost too; leaving it out (V_abs = r_abs / (1 - gamma)) makes
   ending an episode the way to stop paying it. Measured on Hopper (100k steps, the
   absorbing state without the term): over the second half of training D paid the
   imitator 0.10-0.14 a step and alpha E[log pi] cost it 0.15-0.18, so every step lived
   lowered the soft value, and the imitator fell after 100-217 steps. The kit estimates
   alpha E[log pi] at every D update from the current actor on the latest window's
   states (:func:`entropy_cost`, ``FrameReplayBuffer.entropy_cost``) under the option
   ``absorbing_entropy``, so that ending compares r_abs with r. Measured with it (the same
   run, seed 0): 0.067 against 0.092 without, the episodes as short as before; the term
   is consistent, not decisive, and stays off by default.

   The constant-reward control pays nothing after the episode ends (r_abs = 0): its
   survival level is the constant paid while alive.

Pseudocode::

    D_phi <- random; replay <- {}; tau_e <- expert stacks; p_e <- demos ended early / stacks
    for env step n = 1 .. N:
        a ~ pi(s) (uniform for the first learning_starts steps); step; replay.add(frame)
        if n % disc_every == 0 and n >= learning_starts:
            update D on the last disc_every transitions' stacks
            r_abs <- D's reward at logit log(p_i / p_e), clipped to D's real pay
        if n >= learning_starts and n % train_freq == 0:
            draw a minibatch; rebuild its stacks; r <- -log D(x) (+ absorbing value)
            SAC update of the critics, the actor and the entropy temperature

Options: :class:`SACOptions` (``config.method_options``); D's architecture is
``config.disc``, its schedule ``disc_every`` and ``disc_epochs`` of the options. The
run checkpoints every ``checkpoint_every`` env steps, replay buffer included, and resumes
from the last checkpoint. ``control="constant-reward"`` pays a constant instead of D;
``control="random-video"`` is not supported.
"""

from __future__ import annotations

import dataclasses
import time
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback

from ifo_kit.methods.options import MethodOptions

#: frame numbers of a stack relative to its newest frame's number t+1: o_{t-2} .. o_{t+1}
STACK_FRAMES = np.array([-3, -2, -1, 0])
CHECKPOINT = "checkpoint.pt"
#: expert stacks whose pay (with the latest window's) bounds r_abs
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
        buffer: the run's :class:`FrameReplayBuffer` (its terminations give p_i; its
            latest ``window`` transitions and ``expert_stacks`` give D's range of pay).
        expert_stacks: (N, 4, H, W) uint8, a sample of the expert's stacks.
        expert_terminated: the fraction p_e of the expert's stacks that end a demo before
            its time limit.
        reward_form: D's reward form.
        window: transitions of the latest D window whose pay bounds r_abs.
    """

    def __init__(self, buffer, expert_stacks: np.ndarray, expert_terminated: float,
                 reward_form: str, window: int):
        self.buffer, self.expert_stacks = buffer, expert_stacks
        self.p_expert, self.reward_form, self.window = float(expert_terminated), reward_form, window

    def p_imitator(self) -> float:
        size = self.buffer.size()
        return float(self.buffer.terminal(np.arange(size)).mean()) if size else 0.0

    def __call__(self) -> float:
        stacks = self.buffer.stacks(self.buffer.latest(self.window))
        real = np.concatenate([self.buffer.reward_fn(stacks),
                               self.buffer.reward_fn(self.expert_stacks)])
        return absorbing_reward_at_optimum(self.p_imitator(), self.p_expert, real,
                                           self.reward_form)


@dataclass
class SACOptions(MethodOptions):
    """Settings of ``proprio-sac`` (``ImitationConfig.method_options``)."""

    BOOKKEEPING = ("checkpoint_every", "reward_cache")

    #: transitions the replay buffer keeps (frames are allocated lazily)
    buffer_size: int = 1_000_000
    #: env steps of a uniform random policy before the first update (of D and of SAC)
    learning_starts: int = 5_000
    #: transitions per SAC minibatch
    batch_size: int = 256
    #: Adam step size of the actor, the critics and the temperature
    learning_rate: float = 3e-4
    #: discount factor
    gamma: float = 0.99
    #: Polyak rate of the target critics
    tau: float = 0.005
    #: env steps between SAC updates
    train_freq: int = 1
    #: SAC gradient steps per update
    gradient_steps: int = 1
    #: hidden widths of the actor's and the critics' MLPs
    net_arch: tuple = (256, 256)
    #: env steps between D updates; each trains on the latest disc_every transitions
    disc_every: int = 1_000
    #: passes over each window's imitator stacks per D update; replaces
    #: ``disc.epochs_per_iteration`` (PPO's 0.25): SAC changes the policy every env step,
    #: so D trains 4x as much to keep up with it (DAC updates D as often as the policy)
    disc_epochs: float = 1.0
    #: DAC's absorbing state for terminal transitions (False: SAC's plain target y = r)
    absorbing: bool = True
    #: charge the absorbing state SAC's entropy cost alpha E[log pi] per step, as every
    #: other state's soft value is (False: V_abs = r_abs / (1 - gamma); measured on
    #: Hopper, the term did not help, README)
    absorbing_entropy: bool = False
    #: env steps between checkpoints (the replay buffer included: about 4 KB a step)
    checkpoint_every: int = 25_000
    #: pay each replay slot once per D (``FrameReplayBuffer.reward_version``) instead of
    #: at every draw: the same rewards, fewer forward passes of D
    reward_cache: bool = True

    def __post_init__(self):
        self.net_arch = tuple(int(width) for width in self.net_arch)
        self._require(min(self.buffer_size, self.batch_size, self.train_freq,
                          self.gradient_steps, self.disc_every, self.checkpoint_every) >= 1,
                      "buffer_size, batch_size, train_freq, gradient_steps, disc_every and "
                      "checkpoint_every must be >= 1")
        self._require(self.learning_starts >= 0, "learning_starts must be >= 0")
        self._require(self.disc_epochs > 0, f"disc_epochs must be > 0, got {self.disc_epochs}")
        self._require(0.0 < self.gamma < 1.0, f"gamma must be in (0, 1), got {self.gamma}")


class FrameReplayBuffer(ReplayBuffer):
    """SB3's replay buffer plus the video of every transition, kept as single frames.

    Slot j (one transition; one env only) holds, beside SB3's arrays: ``frames[j]`` =
    o_{t+1}, (H, W) uint8, from ``info["frame_stack"][-1]``; ``frame_index[j]`` = t+1;
    ``episode[j]``, the episode's number. ``first_frames[e]`` is episode e's o_0, kept
    while a transition of e is in the buffer.

    Rewards stored by SB3 are never read: :meth:`sample` pays each drawn transition with
    ``reward_fn`` (stacks (B, 4, H, W) uint8 -> (B,) float32, the current D), plus, with
    ``absorbing``, ``gamma * absorbing_value`` where the episode terminated (``dones``
    and not a time limit, SB3's ``timeouts``). Each :meth:`sample` (one per SAC gradient
    step) first moves ``absorbing_value`` one step towards r_abs / (1 - gamma), at the
    target critics' rate ``tau``; r_abs comes from ``absorbing_reward_fn`` (() -> float,
    :class:`AbsorbingReward` for D), once per D: whoever changes what ``reward_fn`` pays
    (a D update, loading D's weights) calls :meth:`reward_changed`.

    With ``reward_version`` set (() -> int, e.g. the reward model's update count), a
    slot's reward is also computed once per D and reused while the version stays the
    same: between two D updates SAC draws each slot many times (1,000 gradient steps of
    256 draw 256,000 slots, from a buffer of 100,000 about 92,000 distinct ones), and D's
    forward pass took 45% of SAC's training time in a profile. Without it every draw asks
    D again.
    """

    def __init__(self, buffer_size, observation_space, action_space, device="cpu",
                 n_envs: int = 1, optimize_memory_usage: bool = False,
                 handle_timeout_termination: bool = True, frame_shape=(64, 64),
                 gamma: float = 0.99, absorbing: bool = True, tau: float = 0.005):
        if n_envs != 1:
            raise ValueError(f"FrameReplayBuffer rebuilds stacks from consecutive slots of "
                             f"one env; got n_envs={n_envs}")
        if optimize_memory_usage or not handle_timeout_termination:
            raise ValueError("FrameReplayBuffer needs next observations stored and time "
                             "limits told apart from terminations")
        super().__init__(buffer_size, observation_space, action_space, device, n_envs=1,
                         optimize_memory_usage=False, handle_timeout_termination=True)
        self.frame_shape = tuple(frame_shape)
        self.frames = np.zeros((self.buffer_size, *self.frame_shape), np.uint8)
        self.frame_index = np.zeros(self.buffer_size, np.int64)
        self.episode = np.full(self.buffer_size, -1, np.int64)
        self.first_frames: OrderedDict[int, np.ndarray] = OrderedDict()
        self.n_episodes = 0
        self.gamma, self.absorbing, self.tau = float(gamma), bool(absorbing), float(tau)
        #: V_abs, the absorbing state's value (reward units x steps), learned from 0
        self.absorbing_value = 0.0
        #: alpha E[log pi]: what a step costs the soft value in entropy, charged to x_abs
        #: too (0 until the first estimate)
        self.entropy_cost = 0.0
        self._reward_fn, self._absorbing_reward = None, None
        #: () -> r_abs, the absorbing state's reward under the current reward_fn
        self.absorbing_reward_fn = None
        #: () -> int, changes whenever ``reward_fn`` pays differently (None: no caching)
        self.reward_version = None
        self._seen_version = None
        # per slot: its reward under D number ``_cached_under`` (-1: none); D number
        # ``_generation`` counts reward_changed() calls
        self._generation = 0
        self._cached_reward = np.zeros(self.buffer_size, np.float32)
        self._cached_under = np.full(self.buffer_size, -1, np.int64)

    @property
    def reward_fn(self):
        """stacks (B, 4, H, W) uint8 -> (B,) float32: what every sampled transition is
        paid (the current D's reward; its sign and form are ``DiscriminatorConfig``'s)."""
        return self._reward_fn

    @reward_fn.setter
    def reward_fn(self, fn) -> None:
        self._reward_fn = fn
        self.reward_changed()

    def reward_changed(self) -> None:
        """Forget the cached rewards (r_abs and, with ``reward_version``, each slot's):
        ``reward_fn`` pays differently from now on."""
        self._absorbing_reward = None
        self._generation += 1

    def _follow_version(self) -> None:
        """reward_changed() if ``reward_version`` says D has changed since last asked."""
        if self.reward_version is not None:
            version = self.reward_version()
            if version != self._seen_version:
                self._seen_version = version
                self.reward_changed()

    # ------------------------------------------------------------------ storing
    def add(self, obs, next_obs, action, reward, done, infos) -> None:
        info = infos[0]
        stack, index = np.asarray(info["frame_stack"]), int(info["frame_index"])
        if index == 1:  # a new episode: its stack is (o_0, o_0, o_0, o_1)
            self.first_frames[self.n_episodes] = stack[0].copy()
            self.n_episodes += 1
        elif self.n_episodes == 0:
            raise ValueError(f"the first transition stored has frame index {index}, not 1: "
                             "the buffer must see every episode from its start")
        slot = self.pos
        self.frames[slot] = stack[-1]
        self.frame_index[slot] = index
        self.episode[slot] = self.n_episodes - 1
        self._cached_under[slot] = -1  # a new transition: its reward is not known yet
        super().add(obs, next_obs, action, reward, done, infos)
        if self.full:  # forget the o_0 of episodes with no transition left
            oldest = int(self.episode[self.pos])
            while self.first_frames and next(iter(self.first_frames)) < oldest:
                self.first_frames.popitem(last=False)

    # ---------------------------------------------------------------- rebuilding
    def stacks(self, indices) -> np.ndarray:
        """(B, 4, H, W) uint8: the stacks (o_{t-2}, o_{t-1}, o_t, o_{t+1}) of the
        transitions at slots ``indices``, as the rollout's ``info["frame_stack"]``."""
        indices, numbers, slots = self._stack_slots(indices)
        out = self.frames[slots]
        for row, column in zip(*np.nonzero(numbers == 0)):
            out[row, column] = self.first_frames[int(self.episode[indices[row]])]
        return out

    def _stack_slots(self, indices):
        """(indices, numbers, slots): each stack's frame numbers (B, 4), clamped at 0,
        and the slots that hold those frames (meaningful where the number is > 0)."""
        indices = np.asarray(indices, dtype=np.int64)
        newest = self.frame_index[indices]
        numbers = np.maximum(newest[:, None] + STACK_FRAMES[None, :], 0)
        slots = (indices[:, None] - (newest[:, None] - numbers)) % self.buffer_size
        return indices, numbers, slots

    def valid(self, indices) -> np.ndarray:
        """(B,) bool: the stack of each slot can be rebuilt (its earlier frames have not
        been overwritten: only the oldest few slots of a full buffer can fail)."""
        indices, numbers, slots = self._stack_slots(indices)
        episode = self.episode[indices]
        same = (self.episode[slots] == episode[:, None]) | (numbers == 0)
        # episodes whose o_0 is kept form one contiguous range (the oldest are forgotten)
        oldest_kept = next(iter(self.first_frames)) if self.first_frames else self.n_episodes
        has_first = (episode >= oldest_kept) & (episode < self.n_episodes)
        return same.all(axis=1) & (has_first | (numbers > 0).all(axis=1)) & (episode >= 0)

    def latest(self, n: int) -> np.ndarray:
        """Slots of the ``n`` most recently added transitions that can be rebuilt."""
        size = self.size()
        n = min(n, size)
        indices = (self.pos - 1 - np.arange(n)[::-1]) % self.buffer_size
        return indices[self.valid(indices)]

    def terminal(self, indices) -> np.ndarray:
        """(B,) bool: the transition ended its episode by termination (not a time limit)."""
        indices = np.asarray(indices, dtype=np.int64)
        return (self.dones[indices, 0] > 0) & (self.timeouts[indices, 0] == 0)

    # ------------------------------------------------------------------ sampling
    def sample(self, batch_size: int, env=None):
        """A minibatch of transitions whose stacks can be rebuilt, paid by the current D."""
        upper = self.buffer_size if self.full else self.pos
        indices = np.random.randint(0, upper, size=batch_size)
        bad = ~self.valid(indices)
        while bad.any():  # only the oldest slots of a full buffer: redraw them
            indices[bad] = np.random.randint(0, upper, size=int(bad.sum()))
            bad = ~self.valid(indices)
        if self.absorbing:
            self.update_absorbing_value()
        return self._get_samples(indices, env=env)

    def absorbing_reward(self) -> float:
        """r_abs from ``absorbing_reward_fn``, asked once per D (not per gradient step:
        cached until :meth:`reward_changed`)."""
        if self.absorbing_reward_fn is None:
            raise RuntimeError("FrameReplayBuffer.absorbing_reward_fn is not set: nothing "
                               "says what the absorbing state pays")
        self._follow_version()
        if self._absorbing_reward is None:
            self._absorbing_reward = float(self.absorbing_reward_fn())
        return self._absorbing_reward

    def update_absorbing_value(self) -> float:
        """One fixed-point step V_abs <- (1 - tau) V_abs + tau (r_abs - entropy_cost +
        gamma V_abs)."""
        target = self.absorbing_reward() - self.entropy_cost + self.gamma * self.absorbing_value
        self.absorbing_value = (1 - self.tau) * self.absorbing_value + self.tau * target
        return self.absorbing_value

    def _get_samples(self, batch_inds, env=None):
        samples = super()._get_samples(batch_inds, env=env)
        rewards = self.transition_rewards(batch_inds).reshape(-1, 1)
        return samples._replace(rewards=self.to_torch(rewards))

    def transition_rewards(self, indices) -> np.ndarray:
        """(B,) float32: each transition's reward under the current ``reward_fn``, with
        ``gamma * absorbing_value`` added to terminal transitions."""
        if self.reward_fn is None:
            raise RuntimeError("FrameReplayBuffer.reward_fn is not set: nothing pays the "
                               "transitions")
        indices = np.asarray(indices, dtype=np.int64)
        if self.reward_version is None:
            rewards = np.asarray(self.reward_fn(self.stacks(indices)), dtype=np.float32)
        else:
            self._follow_version()
            unknown = np.unique(indices[self._cached_under[indices] != self._generation])
            if len(unknown):  # D's forward only for slots it has not paid yet
                self._cached_reward[unknown] = self.reward_fn(self.stacks(unknown))
                self._cached_under[unknown] = self._generation
            rewards = self._cached_reward[indices]
        if self.absorbing:
            rewards = rewards + self.terminal(indices) * np.float32(
                self.gamma * self.absorbing_value)
        return rewards.astype(np.float32)

    # --------------------------------------------------------------- checkpoints
    ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones",
              "timeouts", "frames", "frame_index", "episode")

    def state_dict(self) -> dict:
        """The filled part of every array, the episode bookkeeping, the write position."""
        size = self.size()
        return {"arrays": {name: getattr(self, name)[:size].copy() for name in self.ARRAYS},
                "first_frames_ids": np.array(list(self.first_frames), np.int64),
                "first_frames": np.stack(list(self.first_frames.values())) if
                self.first_frames else np.zeros((0, *self.frame_shape), np.uint8),
                "pos": int(self.pos), "full": bool(self.full),
                "n_episodes": int(self.n_episodes),
                "absorbing_value": float(self.absorbing_value),
                "entropy_cost": float(self.entropy_cost)}

    def load_state_dict(self, state: dict) -> None:
        for name, array in state["arrays"].items():
            array = np.asarray(array)
            getattr(self, name)[:len(array)] = array
        ids, frames = np.asarray(state["first_frames_ids"]), np.asarray(state["first_frames"])
        self.first_frames = OrderedDict((int(i), f) for i, f in zip(ids, frames))
        self.pos, self.full = int(state["pos"]), bool(state["full"])
        self.n_episodes = int(state["n_episodes"])
        self.absorbing_value = float(state["absorbing_value"])
        self.entropy_cost = float(state.get("entropy_cost", 0.0))
        self.reward_changed()  # a new generation: no cached reward is taken as current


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


class DiscriminatorSchedule(BaseCallback):
    """Every ``every`` env steps from ``learning_starts`` on: D's update on the stacks of
    the latest ``every`` transitions, and the logs.

    Attributes:
        updates: D updates so far (a run's "iterations").
        last_stats: D's latest update statistics.
        seconds: time spent updating D in this session.
    """

    def __init__(self, reward_model, every: int, learning_starts: int, absorbing: bool,
                 absorbing_entropy: bool = False):
        super().__init__()
        self.reward_model, self.every = reward_model, every
        self.learning_starts, self.absorbing = learning_starts, absorbing
        self.absorbing_entropy = absorbing_entropy
        self.updates, self.last_stats, self.seconds = 0, {}, 0.0

    def _on_step(self) -> bool:
        steps = self.model.num_timesteps
        if steps % self.every or steps < max(self.learning_starts, 1):
            return True
        start = time.perf_counter()
        buffer = self.model.replay_buffer
        indices = buffer.latest(self.every)
        stacks = buffer.stacks(indices)
        n_terminal = int(buffer.terminal(indices).sum())
        self.last_stats = self.reward_model.update({"frame_stack": stacks})
        buffer.reward_changed()
        rewards = buffer.reward_fn(stacks)  # the updated D's pay, for the logs
        self.updates += 1
        self.seconds += time.perf_counter() - start
        for key, value in self.last_stats.items():
            self.logger.record(f"disc/{key}", value)
        self.logger.record("imitation/iteration", self.updates)
        self.logger.record("imitation/learned_reward_mean", float(np.mean(rewards)))
        self.logger.record("imitation/learned_reward_std", float(np.std(rewards)))
        self.logger.record("imitation/terminal_transitions", n_terminal)
        if self.absorbing and self.absorbing_entropy:
            buffer.entropy_cost = entropy_cost(self.model, buffer.observations[indices, 0])
            self.logger.record("imitation/entropy_cost", buffer.entropy_cost)
        if self.absorbing:  # what ending an episode is worth, to the current D
            self.last_stats = {**self.last_stats, "absorbing_reward": buffer.absorbing_reward(),
                               "absorbing_value": buffer.absorbing_value}
            self.logger.record("imitation/absorbing_reward", self.last_stats["absorbing_reward"])
            self.logger.record("imitation/absorbing_value", buffer.absorbing_value)
        return True


class Progress(BaseCallback):
    """Learning-curve points every ``curve_every`` env steps and checkpoints every
    ``checkpoint_every``, both also at the end of the budget.

    Args:
        point: (env steps) -> one learning-curve point (appended to ``curve``).
        save: () -> None, writes the checkpoint.
    """

    def __init__(self, point, save, curve_every: int, checkpoint_every: int, steps: int):
        super().__init__()
        self.point, self.save = point, save
        self.curve_every, self.checkpoint_every, self.steps = curve_every, checkpoint_every, steps
        self.seconds = 0.0

    def _on_step(self) -> bool:
        steps = self.model.num_timesteps
        if steps % self.curve_every == 0 or steps == self.steps:
            start = time.perf_counter()
            self.point(steps)
            self.seconds += time.perf_counter() - start
        if steps % self.checkpoint_every == 0 or steps == self.steps:
            self.save()
        return True


def make_sac(config, options: SACOptions, venv, buffer_kwargs: dict):
    """SB3 SAC over the proprioceptive state, with :class:`FrameReplayBuffer`."""
    from stable_baselines3 import SAC

    return SAC("MlpPolicy", venv, learning_rate=options.learning_rate,
               buffer_size=options.buffer_size, learning_starts=options.learning_starts,
               batch_size=options.batch_size, tau=options.tau, gamma=options.gamma,
               train_freq=options.train_freq, gradient_steps=options.gradient_steps,
               replay_buffer_class=FrameReplayBuffer, replay_buffer_kwargs=buffer_kwargs,
               policy_kwargs={"net_arch": list(options.net_arch)}, seed=config.seed,
               device="cpu", verbose=0)


def expert_termination_rate(video) -> float:
    """p_e: demos that ended before their time limit (terminated: e.g. the car reached the
    flag) per expert stack (one stack per transition)."""
    import gymnasium as gym

    limit = gym.spec(video.env_id).max_episode_steps
    k = video.frames_per_step
    terminated = sum(1 for v in video.videos if limit and (len(v) - 1) // k < limit)
    transitions = sum((len(v) - 1) // k for v in video.videos)
    return terminated / transitions if transitions else 0.0


def sac_state(model) -> dict:
    """The SAC learner's weights, optimisers and temperature, as plain data."""
    state = {"policy": model.policy.state_dict(),
             "actor_optimizer": model.actor.optimizer.state_dict(),
             "critic_optimizer": model.critic.optimizer.state_dict(),
             "n_updates": int(model._n_updates), "num_timesteps": int(model.num_timesteps)}
    if model.ent_coef_optimizer is not None:
        state["log_ent_coef"] = model.log_ent_coef.detach().clone()
        state["ent_coef_optimizer"] = model.ent_coef_optimizer.state_dict()
    return state


def load_sac_state(model, state: dict) -> None:
    model.policy.load_state_dict(state["policy"])
    model.actor.optimizer.load_state_dict(state["actor_optimizer"])
    model.critic.optimizer.load_state_dict(state["critic_optimizer"])
    model._n_updates, model.num_timesteps = int(state["n_updates"]), int(state["num_timesteps"])
    if "log_ent_coef" in state:
        with torch.no_grad():
            model.log_ent_coef.copy_(torch.as_tensor(state["log_ent_coef"]))
        model.ent_coef_optimizer.load_state_dict(state["ent_coef_optimizer"])


def run(config, video, out_dir: Path, profile: str = "quick", progress_bar: bool = True,
        finish_early: bool = False, **kwargs) -> dict:
    """Train ``proprio-sac``; checkpoints every ``checkpoint_every`` steps and resumes.

    Args:
        config: the run's ImitationConfig (``method_options`` -> :class:`SACOptions`;
            ``ppo_overrides`` and ``scale_rewards`` do not apply).
        video: VideoDemos of the expert (the only expert data used).
        out_dir: run folder: ``checkpoint.pt``, ``logs/progress.csv``, ``policy/``,
            ``reward_model.pt``, ``result.json``, ``curve_policies/step_N/`` (the policy
            of each learning-curve point, N its env steps).
        finish_early: evaluate the checkpoint's policy instead of training on.

    Returns:
        the ``result.json`` record (the schema of every method; ``iterations`` counts D
        updates).
    """
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from ifo_kit.discriminator import DiscriminatorConfig, DiscriminatorTrainer
    from ifo_kit.envs import make_env
    from ifo_kit.evaluation import FINAL_EVAL_SEED, evaluate
    from ifo_kit.experts import Expert
    from ifo_kit.logs import PROGRESS_CSV, IterationLog, iteration_logger
    from ifo_kit.methods.runner import CURVE_POLICIES
    from ifo_kit.rewards import (ConstantReward, DiscriminatorReward, HideTrueReward,
                                 constant_reward_sign)
    from ifo_kit.runs import (atomic_write_json, check_same_run, config_dict, demo_camera,
                              demo_expert, load_checkpoint, result_record, rng_state,
                              run_identity, safe_score, save_checkpoint, set_rng_state)

    if config.control == "random-video":
        raise ValueError("proprio-sac supports control=None or 'constant-reward'")
    if config.render_substeps != 1:
        raise ValueError("proprio-sac rebuilds stacks from one frame per control step: "
                         "render_substeps=1 only")
    options = SACOptions.from_dict(config.method_options)
    if config.disc.epochs_per_iteration != DiscriminatorConfig.epochs_per_iteration:
        raise ValueError("proprio-sac sets D's passes per update with its own option "
                         "disc_epochs (method_options), not disc.epochs_per_iteration")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    identity = run_identity(config, video)
    checkpoint = None
    if (out_dir / CHECKPOINT).exists():
        checkpoint = load_checkpoint(out_dir / CHECKPOINT)
        check_same_run(checkpoint["identity"], identity, out_dir / CHECKPOINT)
    elif finish_early:
        raise ValueError(f"finish_early needs a checkpoint, and {out_dir} has none")
    start_wall = time.time() - (checkpoint["wall_seconds"] if checkpoint else 0.0)
    torch.manual_seed(config.seed)
    np.random.seed(config.seed)

    if config.control == "constant-reward":
        reward_model = ConstantReward(constant_reward_sign(config.env_id))
    else:
        disc = dataclasses.replace(config.disc, epochs_per_iteration=options.disc_epochs)
        expert_stacks = video.stacks()
        reward_model = DiscriminatorReward(DiscriminatorTrainer(expert_stacks, disc,
                                                                seed=config.seed))
    env_kwargs = {}
    if config.fixed_horizon:
        from ifo_kit.domains import get_spec
        env_kwargs = get_spec(config.env_id).fixed_horizon_kwargs
    venv = HideTrueReward(DummyVecEnv([lambda: Monitor(make_env(
        config.env_id, capture=True, observation="state", **env_kwargs))]))
    env_seed = config.seed + (1000 * (checkpoint["num_timesteps"] // options.checkpoint_every)
                              if checkpoint else 0)
    model = make_sac(config, options, venv,
                     {"gamma": options.gamma, "absorbing": options.absorbing,
                      "tau": options.tau})
    venv.seed(env_seed)
    buffer = model.replay_buffer

    def reward_fn(stacks):
        return reward_model.reward({"frame_stack": stacks,
                                    "frame_index": np.zeros(len(stacks), np.int64)})

    buffer.reward_fn = reward_fn
    if config.control == "constant-reward":
        buffer.absorbing_reward_fn = lambda: 0.0   # the pay stops when the episode ends
    else:
        sample = np.random.default_rng(config.seed).choice(
            len(expert_stacks), size=min(len(expert_stacks), ABSORBING_EXPERT_SAMPLE),
            replace=False)
        buffer.absorbing_reward_fn = AbsorbingReward(
            buffer, expert_stacks[np.sort(sample)], expert_termination_rate(video),
            config.disc.reward_form, options.disc_every)
    if options.reward_cache:  # D changes only in its updates (and when loaded)
        buffer.reward_version = lambda: getattr(reward_model, "version", 0)
    schedule = DiscriminatorSchedule(reward_model, options.disc_every,
                                     options.learning_starts, options.absorbing,
                                     options.absorbing_entropy)
    curve, log = [], IterationLog()
    if checkpoint is not None:
        load_sac_state(model, checkpoint["sac"])
        buffer.load_state_dict(checkpoint["replay"])
        reward_model.load_state_dict(checkpoint["reward_model"])
        buffer.reward_changed()
        schedule.updates = int(checkpoint["iteration"])
        curve.extend(checkpoint["curve"])
        log.rows.extend(checkpoint["log_rows"])
        set_rng_state(checkpoint["rng"])
        print(f"resuming from {out_dir / CHECKPOINT} at {checkpoint['num_timesteps']} env steps")

    def snapshot(steps: int):
        # SAC sees raw observations (no VecNormalize), so there are no statistics to
        # freeze; clip_obs and epsilon are then unused
        return Expert.from_algorithm(
            model, obs_rms=None, clip_obs=10.0, epsilon=1e-8, observation="state",
            meta={"env_id": config.env_id, "method": config.method, "seed": config.seed,
                  "steps": int(steps)})

    def point(steps: int) -> None:
        policy = snapshot(steps)
        result = evaluate(policy, config.env_id, config.curve_episodes, seed=500_000 + steps)
        episodes = [info["r"] for info in model.ep_info_buffer] if model.ep_info_buffer else []
        curve.append({"iteration": schedule.updates, "env_steps": int(steps),
                      "true_return": result.mean,
                      "normalized_return": safe_score(config.env_id, result.mean),
                      "train_true_return": float(np.mean(episodes)) if episodes else None,
                      "learned_return": None,
                      "loop_seconds": round(time.time() - start_wall, 2),
                      **{f"disc_{key}": value for key, value in schedule.last_stats.items()}})
        model.logger.record("eval/true_return", result.mean)
        # kept, so that the point can be evaluated again over many episodes
        # (ifo_kit.curve_policies): a 3-episode point cannot tell a worse policy from an
        # unlucky evaluation
        policy.save(out_dir / CURVE_POLICIES / f"step_{steps:08d}")

    def save() -> None:
        save_checkpoint(out_dir / CHECKPOINT, {
            "identity": identity, "config": config_dict(config),
            "iteration": schedule.updates, "num_timesteps": int(model.num_timesteps),
            "sac": sac_state(model), "replay": buffer.state_dict(),
            "reward_model": reward_model.state_dict(), "curve": curve,
            "log_rows": log.rows, "rng": rng_state(), "wall_seconds": time.time() - start_wall})
        log.save_csv(out_dir / "logs" / PROGRESS_CSV)

    curve_every = max(1, config.steps // max(config.curve_points, 1))
    progress = Progress(point, save, curve_every, options.checkpoint_every, config.steps)
    remaining = config.steps - model.num_timesteps
    learn_start = time.perf_counter()
    if remaining > 0 and not finish_early:
        from stable_baselines3.common.callbacks import CallbackList

        model.set_logger(iteration_logger(out_dir / "logs", log))
        model.learn(remaining, callback=CallbackList([schedule, progress]),
                    progress_bar=progress_bar, reset_num_timesteps=checkpoint is None,
                    log_interval=1)
        model.logger.close()
    learn_seconds = time.perf_counter() - learn_start

    final = snapshot(model.num_timesteps)
    final.save(out_dir / "policy")
    save_checkpoint(out_dir / "reward_model.pt", reward_model.state_dict())
    evaluation = evaluate(final, config.env_id, config.eval_episodes, seed=FINAL_EVAL_SEED)
    record = result_record(
        config, video.n_episodes, profile, evaluation, model.num_timesteps,
        schedule.updates, time.time() - start_wall, curve,
        timings={"learn": learn_seconds, "curve_eval": progress.seconds,
                 "disc_update": schedule.seconds},
        expert=demo_expert(video), expert_camera=demo_camera(video),
        **({"finished_early": True} if finish_early else {}))
    atomic_write_json(out_dir / "result.json", record)
    venv.close()
    return record
