"""Oracle references the paper lacks: adversarial imitation from *privileged* expert data.

The paper's learners see only the expert's video. These two read what a video never
gives, so they bound from above what the video-only methods can hope for; the gap
between them and ``proprio`` is what learning from video costs.

* ``gail`` (Ho & Ermon 2016): D over the proprioceptive pair (s_t, a_t), i.e. it uses
  the expert's **states and actions**.
* ``gaifo-state`` (Torabi, Warnell, Stone 2018, state-only GAIfO): D over (s_t, s_{t+1}),
  the expert's **states** but no actions.

Everything else is the paper's loop: the same PPO and MLP policy over proprioception,
the same label convention (expert -> 0, imitator -> 1, ``ifo_kit.discriminator``), the
same loss on logits and the same reward ``r_t = -log D(x_t) = softplus(-logit)``, and the
same schedule (``DiscriminatorConfig``'s learning rate, batch size, epochs per
iteration). Only D's input and network change: an MLP over normalised features instead
of a CNN over frames. The env renders nothing, so these runs are also much cheaper.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn as nn

from ifo_kit.discriminator import discriminator_loss, reward_from_logits

#: what D reads for each oracle method, as ``info`` keys of :class:`envs.ProprioTransition`
FEATURES = {"gail": ("state", "action"), "gaifo-state": ("state", "next_state")}

#: floor of a feature's standard deviation, so a constant feature cannot blow up
MIN_STD = 1e-3


def expert_features(demos, kind: str) -> np.ndarray:
    """The expert's D inputs, (sum T_i, feature_dim) float32.

    Args:
        demos: a DemoSet; its ``privileged`` states (T + 1, obs_dim) and actions
            (T, act_dim) per episode.
        kind: "gail" -> [s_t, a_t]; "gaifo-state" -> [s_t, s_{t+1}].
    """
    if kind not in FEATURES:
        raise ValueError(f"unknown oracle {kind!r}; choose one of {tuple(FEATURES)}")
    privileged = getattr(demos, "privileged", None)
    if privileged is None:
        raise TypeError(f"{kind} reads the expert's proprioceptive data: pass a DemoSet "
                        "(e.g. from record_demos or load_demos), not video only")
    rows = []
    for states, actions in zip(privileged.states, privileged.actions):
        parts = {"state": states[:-1], "next_state": states[1:], "action": actions}
        rows.append(np.concatenate([parts[key] for key in FEATURES[kind]], axis=1))
    return np.concatenate(rows).astype(np.float32)


def imitator_features(batch: dict, kind: str) -> np.ndarray:
    """The imitator's D inputs from a rollout batch, (N, feature_dim) float32."""
    return np.concatenate([np.asarray(batch[key]).reshape(len(batch[key]), -1)
                           for key in FEATURES[kind]], axis=1).astype(np.float32)


class FeatureDiscriminator(nn.Module):
    """MLP: (B, feature_dim) float -> (B,) logits, high = imitator.

    Inputs are standardised with the expert's feature mean and std (fixed buffers,
    saved with the weights), so one learning rate suits every domain.
    """

    logit_imitator_is_high = True

    def __init__(self, mean: np.ndarray, std: np.ndarray, hidden: int = 256):
        super().__init__()
        self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float32))
        self.register_buffer("std", torch.as_tensor(np.maximum(std, MIN_STD),
                                                    dtype=torch.float32))
        self.net = nn.Sequential(nn.Linear(len(mean), hidden), nn.Tanh(),
                                 nn.Linear(hidden, hidden), nn.Tanh(), nn.Linear(hidden, 1))

    def forward(self, features) -> torch.Tensor:
        x = torch.as_tensor(features, dtype=torch.float32)
        return self.net((x - self.mean) / self.std).squeeze(-1)


class TransitionReward:
    """Reward model of the oracle baselines (see the module docstring).

    Args:
        demos: DemoSet of the expert (its privileged states and actions are read).
        config: the run's ImitationConfig; ``config.disc`` gives the schedule. The video
            D's options (spectral norm, gradient penalty, random shift, replay) are not
            implemented here and are refused rather than silently ignored.
        kind: "gail" or "gaifo-state".
    """

    def __init__(self, demos, config, kind: str):
        disc = config.disc
        unsupported = [name for name in ("spectral_norm", "gradient_penalty", "random_shift",
                                         "replay_size") if getattr(disc, name)]
        if unsupported:
            raise ValueError(f"{kind}: discriminator options {unsupported} apply to the "
                             "video discriminator only")
        self.kind, self.disc = kind, disc
        self.info_keys = FEATURES[kind]
        self.expert = torch.from_numpy(expert_features(demos, kind))
        torch.manual_seed(config.seed)
        self.model = FeatureDiscriminator(self.expert.mean(0).numpy(),
                                          self.expert.std(0).numpy(), disc.hidden)
        self.optimizer = torch.optim.Adam(self.model.parameters(), lr=disc.learning_rate)
        self.rng = np.random.default_rng(config.seed)

    def update(self, batch: dict) -> dict:
        """Gradient steps on the latest rollout's transitions against the expert's;
        returns mean ``loss``, ``acc_expert`` (D < 0.5), ``acc_imitator`` (D > 0.5)."""
        imitator = torch.from_numpy(imitator_features(batch, self.kind))
        b = self.disc.batch_size
        steps = self.disc.gradient_steps(len(imitator))
        totals = np.zeros(3)
        self.model.train()
        for _ in range(steps):
            logits_e = self.model(self.expert[self.rng.integers(len(self.expert), size=b)])
            logits_i = self.model(imitator[self.rng.integers(len(imitator), size=b)])
            loss = discriminator_loss(logits_e, logits_i)
            if not torch.isfinite(loss):
                raise FloatingPointError(f"{self.kind} discriminator loss became {loss.item()}")
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            self.optimizer.step()
            totals += [loss.item(), (logits_e < 0).float().mean().item(),
                       (logits_i > 0).float().mean().item()]
        self.model.eval()
        loss, acc_expert, acc_imitator = totals / steps
        return {"loss": loss, "acc_expert": acc_expert, "acc_imitator": acc_imitator}

    @torch.no_grad()
    def reward(self, batch: dict) -> np.ndarray:
        """r = -log D(x) = softplus(-logit), (N,) float32, always > 0 (or -logit under
        ``reward_form="logit"``)."""
        logits = self.model(imitator_features(batch, self.kind))
        return reward_from_logits(logits, self.disc.reward_form).numpy()

    def state_dict(self) -> dict:
        return {"model": self.model.state_dict(), "optimizer": self.optimizer.state_dict(),
                "rng": self.rng.bit_generator.state}

    def load_state_dict(self, state: dict) -> None:
        self.model.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.rng.bit_generator.state = state["rng"]
