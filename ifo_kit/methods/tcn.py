"""TCN baseline: a time-contrastive embedding of the demo video as the reward.

Single-view Time-Contrastive Networks (Sermanet et al. 2018) learn an embedding f(o) of
one 64x64 frame in which frames close in time lie close together; the imitator (a CNN
policy over the frame stack, trained by PPO in the shared loop) is rewarded for a frame
whose embedding is near the expert's frame at the same step. f is trained once, before
the RL loop, on the expert's videos (anchor a, positive p, negative n of one episode)::

    L(f) = E[ max(0, ||f(a) - f(p)||^2 - ||f(a) - f(n)||^2 + margin) ],
    1 <= |t_p - t_a| <= positive_window,    |t_n - t_a| >= negative_gap

f is L2-normalised, so d^2 = 2 - 2 cos in [0, 4]. Transition t compares the newest frame
o_{t+1} with the time-aligned demo frames (each demo clamped to its last frame)::

    d_t^2 = (1/K) sum_k || f(o_{t+1}) - f(o^{(k)}_{t+1}) ||^2          in [0, 4]
    r_t   = 1 - d_t^2 / 4   ("similarity", in [0, 1])   or   -d_t^2   ("neg_sq_distance")

``reward_form="auto"`` (:func:`fair_reward_form`) picks the form whose sign is the
constant-reward control's on the domain: "similarity" where episodes end on failure or at
the time limit (-d^2 would pay for falling at once), "neg_sq_distance" where they end at
a goal. Why: ``docs/implementation_notes.md`` (methods/tcn.py). Options:
:class:`TCNOptions` (``config.method_options``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from ifo_kit.methods.options import MethodOptions
from ifo_kit.methods.proprio import run_adversarial
from ifo_kit.nets import batched_inference, nature_cnn, to_unit_float

#: reward forms of the squared embedding distance d^2 in [0, 4], with their ranges
REWARD_RANGES = {"similarity": (0.0, 1.0), "neg_sq_distance": (-4.0, 0.0)}

def fair_reward_form(env_id: str) -> str:
    """The reward form ``"auto"`` picks on ``env_id``: "similarity" (>= 0) where the
    constant-reward control pays +1, "neg_sq_distance" (<= 0) where it pays -1."""
    from ifo_kit.rewards import constant_reward_sign

    return "similarity" if constant_reward_sign(env_id) > 0 else "neg_sq_distance"


def reward_from_sq_distance(sq_distance: torch.Tensor, form: str = "similarity") -> torch.Tensor:
    """Reward of squared distances d^2 in [0, 4] between unit embeddings (``REWARD_RANGES``)."""
    if form == "similarity":
        return 1.0 - sq_distance / 4.0
    if form == "neg_sq_distance":
        return -sq_distance
    raise ValueError(f"unknown TCN reward form {form!r}; choose one of {list(REWARD_RANGES)}")


@dataclass
class TCNOptions(MethodOptions):
    """TCN's settings (``config.method_options``); unknown keys are refused."""

    embedding_dim: int = 32
    #: gradient steps of the triplet loss
    tcn_steps: int = 300
    #: positives lie 1..positive_window frames from the anchor, negatives at least
    #: negative_gap frames (same episode)
    positive_window: int = 3
    negative_gap: int = 15
    #: triplet margin, in squared embedding distance
    margin: float = 0.2
    batch_size: int = 64
    learning_rate: float = 3e-4
    #: "similarity", "neg_sq_distance" or "auto" (:func:`fair_reward_form`)
    reward_form: str = "auto"

    def __post_init__(self):
        forms = ["auto", *REWARD_RANGES]
        self._require(self.reward_form in forms,
                      f"reward_form must be one of {forms}, got {self.reward_form!r}")
        self._require(min(self.embedding_dim, self.tcn_steps, self.positive_window,
                          self.negative_gap, self.batch_size) >= 1,
                      "embedding_dim, tcn_steps, positive_window, negative_gap and "
                      "batch_size must be >= 1")


class FrameEmbedding(nn.Module):
    """CNN: (B, 64, 64) uint8 frames -> (B, embedding_dim) unit vectors."""

    def __init__(self, embedding_dim: int = 32):
        super().__init__()
        self.net = nature_cnn(1, embedding_dim, hidden=128)

    def forward(self, frames) -> torch.Tensor:
        return F.normalize(self.net(to_unit_float(frames).unsqueeze(1)), dim=-1)


def sample_triplets(lengths, n: int, positive_window: int, negative_gap: int,
                    rng: np.random.Generator):
    """Triplets of frame indices within episodes of ``lengths`` frames (episodes of at
    most ``negative_gap`` frames are skipped).

    Returns:
        (episode, anchor, positive, negative), each (n,) int.
    """
    lengths = np.asarray(lengths)
    usable = np.flatnonzero(lengths > negative_gap)
    if len(usable) == 0:
        raise ValueError(f"no episode has more than negative_gap={negative_gap} frames")
    episode = rng.choice(usable, size=n)
    length = lengths[episode]
    anchor = rng.integers(0, length)
    offset = rng.integers(1, positive_window + 1, size=n) * rng.choice([-1, 1], size=n)
    positive = anchor + offset
    positive = np.where((positive < 0) | (positive >= length), anchor - offset, positive)
    positive = np.clip(positive, 0, length - 1)
    before = np.maximum(anchor - negative_gap + 1, 0)          # frames [0, before)
    after = np.maximum(length - (anchor + negative_gap), 0)   # frames [anchor+gap, length)
    pick = rng.random(n) * (before + after)
    negative = np.where(pick < before, pick, anchor + negative_gap + (pick - before))
    negative = np.minimum(negative.astype(int), length - 1)
    return episode, anchor, positive, negative


def triplet_loss(anchor, positive, negative, margin: float) -> torch.Tensor:
    """Mean hinge max(0, d(a, p)^2 - d(a, n)^2 + margin) over (B, dim) embeddings."""
    d_pos = (anchor - positive).pow(2).sum(-1)
    d_neg = (anchor - negative).pow(2).sum(-1)
    return F.relu(d_pos - d_neg + margin).mean()


def train_embedding(videos, options: TCNOptions, seed: int) -> tuple[FrameEmbedding, list]:
    """Fit f on the demo videos with the triplet loss; returns f and the loss per step."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    model = FrameEmbedding(options.embedding_dim)
    optimizer = torch.optim.Adam(model.parameters(), lr=options.learning_rate)
    lengths, losses = [len(v) for v in videos], []
    for _ in range(options.tcn_steps):
        ep, a, p, n = sample_triplets(lengths, options.batch_size, options.positive_window,
                                      options.negative_gap, rng)
        frames = [np.stack([videos[e][i] for e, i in zip(ep, idx)]) for idx in (a, p, n)]
        loss = triplet_loss(*(model(f) for f in frames), options.margin)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    model.eval()
    return model, losses


def embed_demos(model: FrameEmbedding, videos) -> torch.Tensor:
    """(n_demos, horizon, dim) embeddings of every demo frame, a shorter demo repeating
    its last frame."""
    horizon = max(len(v) for v in videos)
    return torch.stack([
        batched_inference(model, np.concatenate([v, np.repeat(v[-1:], horizon - len(v), 0)]))
        for v in videos])


class TCNReward:
    """Reward model of the shared loop: trains f on ``reference`` video once, then rewards
    each transition by its newest frame's similarity to the time-aligned demo frames."""

    info_keys = ("frame_stack", "frame_index")

    def __init__(self, reference, config):
        self.options = TCNOptions.from_dict(config.method_options)
        #: the option, or for "auto" the domain's fair form
        self.reward_form = (fair_reward_form(config.env_id) if self.options.reward_form == "auto"
                            else self.options.reward_form)
        self.reward_range = REWARD_RANGES[self.reward_form]
        self.model, self.losses = train_embedding(reference.videos, self.options, config.seed)
        self.demo_embeddings = embed_demos(self.model, reference.videos)

    def update(self, batch) -> dict:
        """Nothing to learn per rollout; reports the embedding's final triplet loss."""
        return {"tcn_loss": float(np.mean(self.losses[-20:]))}

    def sq_distance(self, batch) -> torch.Tensor:
        """(N,) mean over demos of ||f(o_{t+1}) - f(o^demo_{t+1})||^2, in [0, 4]."""
        embedding = batched_inference(self.model, batch["frame_stack"][:, -1])   # (N, dim)
        index = torch.as_tensor(np.minimum(batch["frame_index"],
                                           self.demo_embeddings.shape[1] - 1))
        aligned = self.demo_embeddings[:, index]                             # (K, N, dim)
        return (aligned - embedding[None]).pow(2).sum(-1).mean(0)

    def reward(self, batch) -> np.ndarray:
        """(N,) float32 in ``self.reward_range``; higher = closer to the demos."""
        return reward_from_sq_distance(self.sq_distance(batch),
                                       self.reward_form).numpy().astype(np.float32)

    def state_dict(self) -> dict:
        return {"model": self.model.state_dict(), "demo_embeddings": self.demo_embeddings,
                "losses": self.losses}

    def load_state_dict(self, state: dict) -> None:
        self.model.load_state_dict(state["model"])
        self.demo_embeddings, self.losses = state["demo_embeddings"], state["losses"]


#: CNN policy over the frame stack; reward from the time-contrastive embedding
run = partial(run_adversarial, observation="pixels", reward_model=TCNReward)
