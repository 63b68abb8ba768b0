"""The replay buffers of the off-policy methods: rewards paid by the current D when a
transition is drawn, and, for ``proprio-sac``, video kept as single frames.

Two things a video reward needs off-policy, that a replay buffer of SB3 does not do:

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

Terminal transitions also get the absorbing state's value here (``absorbing``); what
the absorbing state pays is :mod:`ifo_kit.methods.absorbing`'s.

The classes: :class:`RelabelledReplayBuffer` does 2. and the absorbing value for any
reward model, which reads what :meth:`~RelabelledReplayBuffer.batch` gives it;
:class:`FrameReplayBuffer` adds 1. (D reads frame stacks, ``proprio-sac``);
:class:`StateReplayBuffer` gives D the stored (s_t, s_{t+1}) (``gaifo-state-sac``, the
oracle that reads the expert's states); :class:`TaskRewardReplayBuffer` keeps the task's
own reward beside them (the task-reward control: what the learner earns with no
imitation at all).
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
from stable_baselines3.common.buffers import ReplayBuffer

#: frame numbers of a stack relative to its newest frame's number t+1: o_{t-2} .. o_{t+1}
STACK_FRAMES = np.array([-3, -2, -1, 0])


class RelabelledReplayBuffer(ReplayBuffer):
    """SB3's replay buffer whose rewards are paid by the current D when a minibatch is
    drawn, with DAC's absorbing value for terminal transitions (one env only).

    Rewards stored by SB3 are never read: :meth:`sample` pays each drawn transition with
    ``reward_fn`` (:meth:`batch`'s inputs of D for B slots -> (B,) float32: the current
    D), plus, with ``absorbing``, ``gamma * absorbing_value`` where the episode
    terminated (``dones`` and not a time limit, SB3's ``timeouts``). Each :meth:`sample`
    (one per SAC gradient step) first moves ``absorbing_value`` one step towards
    r_abs / (1 - gamma), at the target critics' rate ``tau``; r_abs comes from
    ``absorbing_reward_fn`` (() -> float; :class:`~ifo_kit.methods.absorbing.AbsorbingReward`
    for D), once per D: whoever changes what ``reward_fn`` pays (a D update, loading D's
    weights) calls :meth:`reward_changed`.

    With ``reward_version`` set (() -> int, e.g. the reward model's update count), a
    slot's reward is also computed once per D and reused while the version stays the
    same: between two D updates SAC draws each slot many times (1,000 gradient steps of
    256 draw 256,000 slots, from a buffer of 100,000 about 92,000 distinct ones), and each
    draw would otherwise run D's forward pass again (its share of SAC's training time:
    ``docs/implementation_notes.md``).

    Subclasses say what D reads: :meth:`batch` (slots -> the reward model's inputs) and,
    where some slots cannot give them, :meth:`valid`.
    """

    def __init__(self, buffer_size, observation_space, action_space, device="cpu",
                 n_envs: int = 1, optimize_memory_usage: bool = False,
                 handle_timeout_termination: bool = True, gamma: float = 0.99,
                 absorbing: bool = True, tau: float = 0.005):
        if n_envs != 1:
            raise ValueError(f"{type(self).__name__} keeps one env's transitions in order; "
                             f"got n_envs={n_envs}")
        if optimize_memory_usage or not handle_timeout_termination:
            raise ValueError(f"{type(self).__name__} needs next observations stored and time "
                             "limits told apart from terminations")
        super().__init__(buffer_size, observation_space, action_space, device, n_envs=1,
                         optimize_memory_usage=False, handle_timeout_termination=True)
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
        """D's inputs (:meth:`batch` of B slots) -> (B,) float32: what every sampled
        transition is paid (the current D's reward; its sign and form are
        ``DiscriminatorConfig``'s)."""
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

    def add(self, obs, next_obs, action, reward, done, infos) -> None:
        self._cached_under[self.pos] = -1  # a new transition: its reward is not known yet
        super().add(obs, next_obs, action, reward, done, infos)

    # ------------------------------------------------------------- what D reads
    def batch(self, indices) -> dict:
        """D's inputs for the transitions at slots ``indices``: the reward model's batch,
        a dict of arrays of len(indices) rows keyed as the rollout's ``info``."""
        raise NotImplementedError

    def valid(self, indices) -> np.ndarray:
        """(B,) bool: :meth:`batch` can be built for each slot (here: every slot)."""
        return np.ones(len(np.asarray(indices)), bool)

    def latest(self, n: int) -> np.ndarray:
        """Slots of the ``n`` most recently added transitions that :meth:`valid` accepts."""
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
        """A minibatch of :meth:`valid` transitions, paid by the current D."""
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
            raise RuntimeError(f"{type(self).__name__}.absorbing_reward_fn is not set: nothing "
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
            raise RuntimeError(f"{type(self).__name__}.reward_fn is not set: nothing pays the "
                               "transitions")
        indices = np.asarray(indices, dtype=np.int64)
        if self.reward_version is None:
            rewards = np.asarray(self.reward_fn(self.batch(indices)), dtype=np.float32)
        else:
            self._follow_version()
            unknown = np.unique(indices[self._cached_under[indices] != self._generation])
            if len(unknown):  # D's forward only for slots it has not paid yet
                self._cached_reward[unknown] = self.reward_fn(self.batch(unknown))
                self._cached_under[unknown] = self._generation
            rewards = self._cached_reward[indices]
        if self.absorbing:
            rewards = rewards + self.terminal(indices) * np.float32(
                self.gamma * self.absorbing_value)
        return rewards.astype(np.float32)

    # --------------------------------------------------------------- checkpoints
    ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")

    def state_dict(self) -> dict:
        """The filled part of every array, the write position, the absorbing value."""
        size = self.size()
        return {"arrays": {name: getattr(self, name)[:size].copy() for name in self.ARRAYS},
                "pos": int(self.pos), "full": bool(self.full),
                "absorbing_value": float(self.absorbing_value),
                "entropy_cost": float(self.entropy_cost)}

    def load_state_dict(self, state: dict) -> None:
        for name, array in state["arrays"].items():
            array = np.asarray(array)
            getattr(self, name)[:len(array)] = array
        self.pos, self.full = int(state["pos"]), bool(state["full"])
        self.absorbing_value = float(state["absorbing_value"])
        self.entropy_cost = float(state.get("entropy_cost", 0.0))
        self.reward_changed()  # a new generation: no cached reward is taken as current


class FrameReplayBuffer(RelabelledReplayBuffer):
    """A :class:`RelabelledReplayBuffer` that keeps the video of every transition as
    single frames, for D over frame stacks (``proprio-sac``).

    Slot j holds, beside SB3's arrays: ``frames[j]`` = o_{t+1}, (H, W) uint8, from
    ``info["frame_stack"][-1]``; ``frame_index[j]`` = t+1; ``episode[j]``, the episode's
    number. ``first_frames[e]`` is episode e's o_0, kept while a transition of e is in the
    buffer. :meth:`batch` rebuilds the stacks (:meth:`stacks`).
    """

    def __init__(self, buffer_size, observation_space, action_space, device="cpu",
                 n_envs: int = 1, optimize_memory_usage: bool = False,
                 handle_timeout_termination: bool = True, frame_shape=(64, 64),
                 gamma: float = 0.99, absorbing: bool = True, tau: float = 0.005):
        super().__init__(buffer_size, observation_space, action_space, device, n_envs,
                         optimize_memory_usage, handle_timeout_termination, gamma=gamma,
                         absorbing=absorbing, tau=tau)
        self.frame_shape = tuple(frame_shape)
        self.frames = np.zeros((self.buffer_size, *self.frame_shape), np.uint8)
        self.frame_index = np.zeros(self.buffer_size, np.int64)
        self.episode = np.full(self.buffer_size, -1, np.int64)
        self.first_frames: OrderedDict[int, np.ndarray] = OrderedDict()
        self.n_episodes = 0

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

    def batch(self, indices) -> dict:
        """``{"frame_stack": (B, 4, H, W) uint8, "frame_index": (B,) int64}`` of the
        transitions at slots ``indices``."""
        indices = np.asarray(indices, dtype=np.int64)
        return {"frame_stack": self.stacks(indices), "frame_index": self.frame_index[indices]}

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

    # --------------------------------------------------------------- checkpoints
    ARRAYS = RelabelledReplayBuffer.ARRAYS + ("frames", "frame_index", "episode")

    def state_dict(self) -> dict:
        """The base's, the frames' and the episodes' bookkeeping."""
        return {**super().state_dict(),
                "first_frames_ids": np.array(list(self.first_frames), np.int64),
                "first_frames": np.stack(list(self.first_frames.values())) if
                self.first_frames else np.zeros((0, *self.frame_shape), np.uint8),
                "n_episodes": int(self.n_episodes)}

    def load_state_dict(self, state: dict) -> None:
        ids, frames = np.asarray(state["first_frames_ids"]), np.asarray(state["first_frames"])
        self.first_frames = OrderedDict((int(i), f) for i, f in zip(ids, frames))
        self.n_episodes = int(state["n_episodes"])
        super().load_state_dict(state)


class StateReplayBuffer(RelabelledReplayBuffer):
    """A :class:`RelabelledReplayBuffer` whose D reads the proprioceptive transition
    (s_t, s_{t+1}) that SB3 stores anyway (``gaifo-state-sac``, an oracle: the expert's
    states are privileged). :meth:`batch` gives ``{"state": (B, obs_dim), "next_state":
    (B, obs_dim)}`` float32; ``next_state`` is the true s_{t+1} also where the episode
    ended (SB3 stores the final observation there, not the reset one).
    """

    def batch(self, indices) -> dict:
        indices = np.asarray(indices, dtype=np.int64)
        return {"state": self.observations[indices, 0].astype(np.float32),
                "next_state": self.next_observations[indices, 0].astype(np.float32)}


class TaskRewardReplayBuffer(StateReplayBuffer):
    """A :class:`StateReplayBuffer` that also keeps each transition's task reward, from
    ``info["true_reward"]`` (``rewards.HideTrueReward`` shows the learner 0), so that the
    task-reward control (:class:`~ifo_kit.rewards.TaskReward`) can pay it back.

    :meth:`batch` adds ``"true_reward"`` (keyed as the rollout's ``info``): (B,) float32,
    the env's reward r(s_t, a_t).
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.task_rewards = np.zeros(self.buffer_size, np.float32)

    def add(self, obs, next_obs, action, reward, done, infos) -> None:
        if "true_reward" not in infos[0]:
            raise ValueError("the task reward is read from info['true_reward']: wrap the env "
                             "in rewards.HideTrueReward")
        self.task_rewards[self.pos] = float(infos[0]["true_reward"])
        super().add(obs, next_obs, action, reward, done, infos)

    def batch(self, indices) -> dict:
        indices = np.asarray(indices, dtype=np.int64)
        return {**super().batch(indices), "true_reward": self.task_rewards[indices].copy()}

    ARRAYS = StateReplayBuffer.ARRAYS + ("task_rewards",)
