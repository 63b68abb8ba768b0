"""TCN baseline: a time-contrastive embedding of the demo video as the reward.

Single-view Time-Contrastive Networks (Sermanet et al. 2018): an embedding f(o) of one
64x64 frame is trained on the expert's videos with a triplet loss, where frames near in
time are positives and frames far in time are negatives::

    L = E[ max(0, ||f(a) - f(p)||^2 - ||f(a) - f(n)||^2 + margin) ],
    |t_p - t_a| <= positive_window,   |t_n - t_a| >= negative_gap   (same episode)

The imitator's reward for transition t compares its newest frame o_{t+1} with the
*time-aligned* demo frames (same index, clamped to each demo's length), averaged over demos:

    r_t = - mean_k || f(o_{t+1}) - f(o^{(k)}_{t+1}) ||^2      (always <= 0)

Embeddings are L2-normalised, so r_t is in [-4, 0]. The policy, as in the paper's TCN
baseline, sees no proprioception: a CNN over the frame stack. Note the sign: a reward
that is never positive pays an agent for ending episodes early, the mirror image of the
survival bias of -log D.

``method_options``: ``embedding_dim`` (32), ``tcn_steps`` (gradient steps, 300),
``positive_window`` (frames, 3), ``negative_gap`` (frames, 15), ``margin`` (0.2).
"""

from __future__ import annotations

from functools import partial

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from ifo_kit.methods.runner import run_adversarial


class FrameEmbedding(nn.Module):
    """CNN: (B, 64, 64) uint8 frames -> (B, embedding_dim) unit vectors."""

    def __init__(self, embedding_dim: int = 32):
        super().__init__()
        self.net = nn.Sequential(
            nn.Conv2d(1, 16, 8, stride=4), nn.ReLU(), nn.Conv2d(16, 32, 4, stride=2), nn.ReLU(),
            nn.Conv2d(32, 32, 3), nn.ReLU(), nn.Flatten(), nn.Linear(32 * 4 * 4, 128),
            nn.ReLU(), nn.Linear(128, embedding_dim))

    def forward(self, frames) -> torch.Tensor:
        if isinstance(frames, np.ndarray):
            frames = torch.from_numpy(frames)
        x = frames.float().div(255.0).unsqueeze(1)
        return F.normalize(self.net(x), dim=-1)


def sample_triplets(lengths, n: int, positive_window: int, negative_gap: int,
                    rng: np.random.Generator):
    """Triplets of frame indices within episodes.

    Args:
        lengths: frames per episode (T + 1 each); episodes shorter than
            ``negative_gap + 1`` frames are skipped.
        n: triplets to draw.

    Returns:
        (episode, anchor, positive, negative), each (n,) int: ``1 <= |positive - anchor|
        <= positive_window`` and ``|negative - anchor| >= negative_gap``, all in range.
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
    # negatives: uniform over the frames at least negative_gap away, on either side
    before = np.maximum(anchor - negative_gap + 1, 0)          # frames [0, before)
    after = np.maximum(length - (anchor + negative_gap), 0)   # frames [anchor+gap, length)
    pick = rng.random(n) * (before + after)
    negative = np.where(pick < before, pick, anchor + negative_gap + (pick - before))
    negative = np.minimum(negative.astype(int), length - 1)
    return episode, anchor, positive, negative


def triplet_loss(anchor, positive, negative, margin: float) -> torch.Tensor:
    d_pos = (anchor - positive).pow(2).sum(-1)
    d_neg = (anchor - negative).pow(2).sum(-1)
    return F.relu(d_pos - d_neg + margin).mean()


class TCNReward:
    """Trains the embedding on ``reference`` video once; the reward is then fixed."""

    def __init__(self, reference, config):
        options = {"embedding_dim": 32, "tcn_steps": 300, "positive_window": 3,
                   "negative_gap": 15, "margin": 0.2, "batch_size": 64,
                   **config.method_options}
        self.options = options
        torch.manual_seed(config.seed)
        rng = np.random.default_rng(config.seed)
        self.model = FrameEmbedding(options["embedding_dim"])
        optimizer = torch.optim.Adam(self.model.parameters(), lr=3e-4)
        videos = reference.videos
        self.losses = []
        for _ in range(options["tcn_steps"]):
            ep, a, p, n = sample_triplets([len(v) for v in videos], options["batch_size"],
                                          options["positive_window"], options["negative_gap"],
                                          rng)
            frames = [np.stack([videos[e][i] for e, i in zip(ep, idx)]) for idx in (a, p, n)]
            loss = triplet_loss(*(self.model(f) for f in frames), options["margin"])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            self.losses.append(loss.item())
        self.model.eval()
        with torch.no_grad():
            horizon = max(len(v) for v in videos)
            # (n_demos, horizon, dim); a demo shorter than the horizon repeats its last frame
            self.demo_embeddings = torch.stack([
                self.model(np.concatenate([v, np.repeat(v[-1:], horizon - len(v), 0)]))
                for v in videos])

    def update(self, batch) -> dict:
        return {"tcn_loss": float(np.mean(self.losses[-20:]))}

    @torch.no_grad()
    def reward(self, batch) -> np.ndarray:
        """(N,) float32 in [-4, 0]: minus the mean squared embedding distance between
        each stack's newest frame and the demos' frames of the same index."""
        stacks, indices = batch["frame_stack"], batch["frame_index"]
        out = []
        for start in range(0, len(stacks), 1024):
            emb = self.model(stacks[start:start + 1024, -1])
            idx = torch.as_tensor(np.minimum(indices[start:start + 1024],
                                             self.demo_embeddings.shape[1] - 1))
            aligned = self.demo_embeddings[:, idx]                 # (n_demos, B, dim)
            out.append(-(aligned - emb[None]).pow(2).sum(-1).mean(0))
        return torch.cat(out).numpy().astype(np.float32)

    def state_dict(self) -> dict:
        return {"model": self.model.state_dict(), "demo_embeddings": self.demo_embeddings,
                "losses": self.losses}

    def load_state_dict(self, state: dict) -> None:
        self.model.load_state_dict(state["model"])
        self.demo_embeddings, self.losses = state["demo_embeddings"], state["losses"]


#: CNN policy over the frame stack; reward from the time-contrastive embedding.
run = partial(run_adversarial, observation="pixels", reward_model=TCNReward)
