"""``proprio-observer``: the paper's loop with D over *estimated* state transitions.

The imitator knows its own state whenever it renders a frame, so it labels its own video
for free and learns an observer O: frame stack -> proprioceptive state. D compares the
state transitions O reads off the expert's video with those it reads off the imitator's
(the same O on both sides; gaifo-state's D, fed estimates instead of true states)::

    1  initialise pi_theta                             runner.make_learner
    2  initialise O: regress s_k on S_k over a          ObserverReward.__init__:
       random policy's own (stack, state) pairs           rollout_pairs, fit
    3  initialise D over (O(S_t), O(S_{t+1}))           EstimatedStateD (TransitionReward's)
    4  the expert's video tau_e = {o}, nothing else     runner.reference_video (VideoDemos)
    5  for i = 0 .. N:
    6      execute pi_theta, record video and own s     RewardRelabelCallback._on_step
    7      read both videos with O: (O(S_t), O(S_{t+1}))  ObserverReward.update
    8      update D on those estimated transitions      EstimatedStateD.update
    9      add the rollout's (S_k, s_k) to a bounded buffer; regress O on it
   10      PPO with r_t = -log D(O(S_t), O(S_{t+1})), step 7's estimates   .reward

S_k is the 4-frame stack whose newest frame is o_k (clamped at o_0, as every stack of the
kit): the env's ``frame_stack`` of transition t is S_{t+1}, and S_0 = (o_0,) * 4. O
outputs the state in units of its first labels' per-dimension std (:class:`Observer`).
D never reads a true state: the imitator's states are O's labels only, and the expert's
are never read (a video-only method receives ``VideoDemos``). Rollout i is read by the O
trained on the rollouts before it, so its frames are as new to O as the expert's.

Batches hold one env's transitions in time order (``runner.build_venv`` makes one env);
S_t of a batch's first row is the previous batch's last stack (kept in the checkpoint).
Options: :class:`ObserverOptions`; D: ``config.disc`` as for gaifo-state.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from ifo_kit.envs import frame_stacks, make_env
from ifo_kit.methods.options import MethodOptions
from ifo_kit.methods.proprio import run_adversarial
from ifo_kit.nets import batched_inference, nature_cnn, to_unit_float
from ifo_kit.rewards import MIN_STD, FeatureDiscriminator, TransitionReward


@dataclass
class ObserverOptions(MethodOptions):
    """Settings of ``proprio-observer`` (``ImitationConfig.method_options``)."""

    #: env steps of a random policy whose (stack, state) pairs O first regresses on
    warmup_steps: int = 8192
    #: O's gradient steps on them, before the loop
    warmup_updates: int = 2000
    #: O's gradient steps after each rollout (on the buffer)
    updates_per_iteration: int = 64
    #: (stack, state) pairs kept, the most recent (16 KB each)
    buffer_size: int = 8192
    #: pairs per gradient step of O
    batch_size: int = 64
    #: Adam step size of O
    learning_rate: float = 3e-4

    def __post_init__(self):
        self._require(min(self.warmup_steps, self.buffer_size, self.batch_size) >= 1
                      and min(self.warmup_updates, self.updates_per_iteration) >= 0
                      and self.learning_rate > 0, "sizes must be >= 1, updates >= 0")


class Observer(nn.Module):
    """CNN: (B, 4, 64, 64) uint8 stacks S_k -> (B, obs_dim) estimates of s_k, standardised
    by ``mean`` and ``std`` (buffers: the first training labels' per-dimension mean and
    std, floored at ``rewards.MIN_STD``). The Nature-DQN encoder, ReLU, one linear head."""

    def __init__(self, mean: np.ndarray, std: np.ndarray):
        super().__init__()
        self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float32))
        self.register_buffer("std", torch.as_tensor(np.maximum(std, MIN_STD), dtype=torch.float32))
        self.net = nature_cnn(4, len(mean))

    def forward(self, stacks) -> torch.Tensor:
        return self.net(to_unit_float(stacks))

    def standardise(self, states) -> torch.Tensor:
        """(B, obs_dim) true states -> O's units (what :meth:`forward` estimates)."""
        return (torch.as_tensor(states, dtype=torch.float32) - self.mean) / self.std

    def estimate(self, stacks, batch_size: int = 1024) -> torch.Tensor:
        """O's estimates of any number of stacks, (B, obs_dim) standardised, no gradients."""
        return batched_inference(self, stacks, batch_size)


def fit(observer: Observer, optimizer, stacks, states, updates: int, batch_size: int,
        rng: np.random.Generator) -> list[float]:
    """``updates`` Adam steps of MSE (standardised units) on pairs drawn uniformly from
    ``stacks`` (N, 4, 64, 64) uint8 and ``states`` (N, obs_dim); returns each step's loss."""
    targets, losses = observer.standardise(states), []
    for _ in range(updates):
        index = rng.integers(len(stacks), size=batch_size)
        loss = F.mse_loss(observer(stacks[index]), targets[index])
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    return losses


def start_stack(stacks: np.ndarray) -> np.ndarray:
    """S_0 = (o_0,) * 4 from the stacks of episodes' first transitions (o_0, .., o_1)."""
    return np.repeat(stacks[:, :1], 4, axis=1)


def rollout_pairs(env_id: str, policy, n_steps: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A policy's own labelled video: every S_k and s_k of ``n_steps`` env steps (episode
    i reset with ``seed + i``), (M, 4, 64, 64) uint8 and (M, obs_dim) float32, M = n_steps
    plus one S_0 per episode. ``policy``: ``predict(obs) -> (action, _)``, or ``None`` for
    a uniformly random one seeded with ``seed``."""
    from ifo_kit.evaluation import RandomPolicy

    env = make_env(env_id, capture=True)
    policy = policy or RandomPolicy(env.action_space, seed=seed)
    stacks, states, episode = [], [], 0
    while len(stacks) < n_steps + episode:
        obs, info = env.reset(seed=seed + episode)
        stacks.append(np.stack([info["frame"]] * 4))
        states.append(obs)
        episode, done = episode + 1, False
        while not done and len(stacks) < n_steps + episode:
            obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
            stacks.append(info["frame_stack"])
            states.append(obs)
            done = terminated or truncated
    env.close()
    return np.stack(stacks), np.asarray(states, np.float32)


def video_pairs(videos) -> tuple[np.ndarray, np.ndarray]:
    """Every S_k of some episodes' frames, and (K, 2) indices (S_t, S_{t+1}) of their
    transitions: (sum T_i + 1, 4, 64, 64) uint8 and int."""
    stacks, pairs, start = [], [], 0
    for frames in videos:
        stacks += [np.repeat(frames[None, :1], 4, axis=1), frame_stacks(frames)]
        pairs.append(start + np.c_[np.arange(len(frames) - 1), np.arange(1, len(frames))])
        start += len(frames)
    return np.concatenate(stacks), np.concatenate(pairs)


class EstimatedStateD(TransitionReward):
    """gaifo-state's D and schedule (``rewards.TransitionReward``: its loss, gradient
    penalty and reward), over (O(S_t), O(S_{t+1})) instead of (s_t, s_{t+1}). Built
    without demos: ``expert`` ((K, 2 obs_dim) float tensor) is set before each update.
    O's units are standardised already, so D's own standardisation is the identity."""

    def __init__(self, config, obs_dim: int):
        unsupported = [name for name in ("spectral_norm", "random_shift", "replay_size")
                       if getattr(config.disc, name)]
        if unsupported:
            raise ValueError(f"proprio-observer: discriminator options {unsupported} "
                             "apply to the video discriminator only")
        self.kind, self.disc, self.info_keys = "gaifo-state", config.disc, ("state", "next_state")
        self.expert = torch.zeros(0, 2 * obs_dim)
        self.model = FeatureDiscriminator(np.zeros(2 * obs_dim), np.ones(2 * obs_dim),
                                          config.disc.hidden)
        self.optimizer = torch.optim.Adam(self.model.parameters(), lr=config.disc.learning_rate)
        self.rng = np.random.default_rng(config.seed)
        self.generator = torch.Generator().manual_seed(config.seed)
        self.version = 0


class ObserverReward:
    """The reward model of ``proprio-observer`` (the module docstring's steps 2, 3, 7-10).

    Args:
        reference: the expert's VideoDemos (``.videos`` only is read).
        config: the run's ImitationConfig (``method_options`` -> :class:`ObserverOptions`).
    """

    #: the stacks, their frame index, and the imitator's own states (O's labels only)
    info_keys = ("frame_stack", "frame_index", "state", "next_state")

    def __init__(self, reference, config):
        if config.render_substeps != 1:
            raise ValueError("proprio-observer reads one frame per control step")
        self.options = options = ObserverOptions.from_dict(config.method_options)
        self.expert_stacks, self.expert_pairs = video_pairs(reference.videos)    # step 4
        self.rng = np.random.default_rng(config.seed)
        torch.manual_seed(config.seed)
        stacks, states = rollout_pairs(config.env_id, None, options.warmup_steps,   # step 2
                                       seed=config.seed + 70_000)
        self.observer = Observer(states.mean(0), states.std(0))
        self.optimizer = torch.optim.Adam(self.observer.parameters(), lr=options.learning_rate)
        self.replay = np.zeros((options.buffer_size, 4, 64, 64), np.uint8)
        self.replay_labels = np.zeros((options.buffer_size, states.shape[1]), np.float32)
        self.replay_count, self.carry, self._cache = 0, None, (None, None)
        self._remember(stacks, states)
        self.losses = self._fit(options.warmup_updates)
        self.d = EstimatedStateD(config, states.shape[1])                          # step 3

    @property
    def version(self) -> int:
        return self.d.version

    def _remember(self, stacks, states) -> None:
        """Add pairs to the ring buffer (the oldest are overwritten)."""
        skipped = max(len(stacks) - len(self.replay), 0)
        self.replay_count += skipped
        stacks, states = stacks[skipped:], states[skipped:]
        slots = (self.replay_count + np.arange(len(stacks))) % len(self.replay)
        self.replay[slots], self.replay_labels[slots] = stacks, states
        self.replay_count += len(stacks)

    def _fit(self, updates: int) -> list[float]:
        n = min(self.replay_count, len(self.replay))
        self.observer.train()
        losses = fit(self.observer, self.optimizer, self.replay[:n], self.replay_labels[:n],
                     updates, self.options.batch_size, self.rng)
        self.observer.eval()
        return losses

    def _previous_stacks(self, batch, carry) -> tuple[np.ndarray, np.ndarray]:
        """S_t of each row (its S_{t+1} is ``frame_stack``), and where S_t = S_0."""
        current = batch["frame_stack"]
        starts = np.asarray(batch["frame_index"]) == 1
        previous = np.concatenate([current[:1] if carry is None else carry[None], current[:-1]])
        previous[starts] = start_stack(current[starts])
        return previous, starts

    def features(self, batch, carry=None, previous=None) -> torch.Tensor:
        """(N, 2 obs_dim) [O(S_t), O(S_{t+1})] of each row; reads only the frames. Without
        ``carry`` (S_t of the first row) a first row that starts no episode pairs S_1 with
        itself."""
        previous = self._previous_stacks(batch, carry)[0] if previous is None else previous
        return torch.cat([self.observer.estimate(previous),
                          self.observer.estimate(batch["frame_stack"])], dim=1)

    def update(self, batch) -> dict:
        """Steps 7-9 on the latest rollout; returns D's statistics plus O's: ``obs_rmse``
        (on this rollout's S_{t+1}, before O trains on it; standardised units) and
        ``obs_loss`` (O's mean training loss this iteration)."""
        previous, starts = self._previous_stacks(batch, self.carry)
        imitator = self.features(batch, previous=previous)                        # step 7
        dim = imitator.shape[1] // 2
        truth = self.observer.standardise(batch["next_state"])
        rmse = (imitator[:, dim:] - truth).pow(2).mean().sqrt().item()
        b, steps = self.d.disc.batch_size, self.d.disc.gradient_steps(len(imitator))
        pairs = self.expert_pairs[self.rng.integers(len(self.expert_pairs), size=b * steps)]
        expert = self.observer.estimate(self.expert_stacks[pairs.ravel()])
        self.d.expert = expert.reshape(len(pairs), 2 * dim)
        stats = self.d.update({"state": imitator[:, :dim],                         # step 8
                               "next_state": imitator[:, dim:]})
        self._cache = (batch["frame_stack"], imitator)                          # for step 10
        self._remember(                                                            # step 9
            np.concatenate([batch["frame_stack"], previous[starts]]),
            np.concatenate([batch["next_state"], batch["state"][starts]]))
        self.carry = batch["frame_stack"][-1].copy()
        losses = self._fit(self.options.updates_per_iteration)
        return {**stats, "obs_rmse": rmse, "obs_loss": float(np.mean(losses)) if losses else 0.0}

    def reward(self, batch) -> np.ndarray:
        """(N,) float32 -log D(O(S_t), O(S_{t+1})) (or -logit): the estimates D was just
        trained on, for the batch of the latest update; else the current O's."""
        stacks, cached = self._cache
        features = cached if stacks is batch["frame_stack"] else self.features(batch)
        dim = features.shape[1] // 2
        return self.d.reward({"state": features[:, :dim], "next_state": features[:, dim:]})

    def state_dict(self) -> dict:
        n = min(self.replay_count, len(self.replay))
        return {"model": {"observer": self.observer.state_dict(),
                          "discriminator": self.d.model.state_dict()},
                "observer_optimizer": self.optimizer.state_dict(), "d": self.d.state_dict(),
                "replay": self.replay[:n], "replay_labels": self.replay_labels[:n],
                "replay_count": self.replay_count, "carry": self.carry,
                "rng": self.rng.bit_generator.state}

    def load_state_dict(self, state: dict) -> None:
        self.observer.load_state_dict(state["model"]["observer"])
        self.optimizer.load_state_dict(state["observer_optimizer"])
        self.d.load_state_dict(state["d"])
        self.replay_count, self.rng.bit_generator.state = int(state["replay_count"]), state["rng"]
        if state.get("replay") is None:   # a final reward_model.pt keeps no buffer
            self.replay_count = 0
        else:
            n = len(state["replay"])
            self.replay[:n] = np.asarray(state["replay"])
            self.replay_labels[:n] = np.asarray(state["replay_labels"])
        carry = state.get("carry")
        self.carry = None if carry is None else np.asarray(carry, np.uint8)
        self._cache = (None, None)


#: MLP policy over proprioception; D reads O's estimates from the frames of both videos.
run = partial(run_adversarial, observation="state", reward_model=ObserverReward)
