"""The video discriminator D_phi: a CNN over stacks of four 64x64 grayscale frames.

Sign convention (the paper's): ``D(x) = sigmoid(logit(x))`` is the probability that
stack ``x`` came from the **imitator** (expert -> label 0, imitator -> label 1); the
network outputs the logit, high = imitator, and probabilities are never formed::

    L(phi) = -( E_imitator[log D(x)] + E_expert[log(1 - D(x))] )
           = E_imitator[softplus(-logit)] + E_expert[softplus(logit)]
    r_t    = -log D(x_t) = softplus(-logit(x_t)) > 0      (high = "looks like the expert")

A positive reward pays for surviving where episodes end early and charges for reaching a
goal; ``reward_form="logit"`` (r_t = -logit, as AIRL) is sign-neutral. The options
(spectral norm, gradient penalty, random shift, view augmentation, replay) are all off by
default, so the default is the paper's D.

``loss="least_squares"`` is AMP's D (Peng et al. 2021, Eq. 6-7) instead: the network's
output keeps its sign (high = imitator) and AMP's score is its negation, d = -output,
regressed to +1 on the expert and -1 on the imitator; its reward is AMP's, in [0, 1]::

    L(phi) = E_expert[(d - 1)^2] + E_imitator[(d + 1)^2] + w/2 E_expert[||grad_x d||^2]
    r_t    = max(0, 1 - (d(x_t) - 1)^2 / 4)                 (``reward_form="amp"``)

Either way output < 0 is D's verdict "expert" (D < 0.5, or d > 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from ifo_kit.nets import batched_inference, nature_cnn, to_unit_float

EXPERT_LABEL = 0.0
IMITATOR_LABEL = 1.0

#: "neg_log_d": r = -log D = softplus(-logit) > 0 (the paper's); "logit": r = -logit;
#: "amp": r = max(0, 1 - (d - 1)^2 / 4) with d = -logit (least squares only)
REWARD_FORMS = ("neg_log_d", "logit", "amp")
#: "logistic": the paper's cross-entropy; "least_squares": AMP's, d = -output to +1/-1
LOSSES = ("logistic", "least_squares")


def reward_from_logits(logits: torch.Tensor, form: str = "neg_log_d") -> torch.Tensor:
    """Imitator reward from D's logits (high logit = imitator), see ``REWARD_FORMS``."""
    if form == "neg_log_d":
        return F.softplus(-logits)
    if form == "logit":
        return -logits
    if form == "amp":   # d = -logits; 1 at d = 1 (expert), 0 at d <= -1 (imitator)
        return (1 - (logits + 1) ** 2 / 4).clamp(min=0)
    raise ValueError(f"unknown reward form {form!r}; choose one of {REWARD_FORMS}")


@dataclass
class DiscriminatorConfig:
    """Architecture and training schedule of D. The field defaults are the paper's D; a
    run that asks nothing of D gets :func:`default_disc_config` of its domain and method.

    Attributes:
        channels: output channels of the three conv layers (Nature-DQN's 8x8/4, 4x4/2,
            3x3/1).
        hidden: width of the fully connected layer.
        learning_rate: Adam step size.
        batch_size: stacks per class per gradient step.
        epochs_per_iteration: passes over the latest rollout's imitator stacks per
            iteration (``ceil(epochs * rollout / batch_size)`` gradient steps).
        steps_per_iteration: a fixed number of gradient steps instead (``None`` = off).
        spectral_norm: spectral normalisation of every layer (Miyato et al. 2018).
        gradient_penalty: weight of (||grad_x logit(x_hat)|| - 1)^2 on random
            interpolates of expert and imitator stacks (Gulrajani et al. 2017); under
            least squares, the w of AMP's w/2 ||grad_x d||^2 on the expert's stacks;
            0 = off.
        random_shift: pixels of random-shift augmentation of both classes; 0 = off.
        view_augment: :func:`random_view` of both classes during training.
        replay_size: imitator stacks kept from earlier iterations, half of each imitator
            batch drawn from them; 0 = off.
        reward_form: "neg_log_d" (r = -log D, the paper's) or "logit" (r = -logit);
            "amp" (AMP's): required with ``loss="least_squares"``, and set there when
            reward_form is left at its default.
        loss: "logistic" (the paper's) or "least_squares" (AMP's, with d = -output:
            +1 = expert; the penalty is then AMP's, the reward form "amp").
    """

    channels: tuple[int, int, int] = (16, 32, 32)
    hidden: int = 256
    learning_rate: float = 3e-4
    batch_size: int = 64
    epochs_per_iteration: float = 0.25
    steps_per_iteration: int | None = None
    spectral_norm: bool = False
    gradient_penalty: float = 0.0
    random_shift: int = 0
    view_augment: bool = False
    replay_size: int = 0
    reward_form: str = "neg_log_d"
    loss: str = "logistic"

    def __post_init__(self):
        if self.reward_form not in REWARD_FORMS:
            raise ValueError(f"unknown reward form {self.reward_form!r}; choose one of "
                             f"{REWARD_FORMS}")
        if self.loss not in LOSSES:
            raise ValueError(f"unknown loss {self.loss!r}; choose one of {LOSSES}")
        if self.loss == "least_squares" and self.reward_form == "neg_log_d":
            self.reward_form = "amp"   # -log D needs a probability, which d is not
        if (self.loss == "least_squares") != (self.reward_form == "amp"):
            raise ValueError(f"reward_form {self.reward_form!r} with loss {self.loss!r}: "
                             "the least-squares D pays reward_form 'amp', and only it does")

    @classmethod
    def from_saved(cls, saved: dict) -> "DiscriminatorConfig":
        """The config a run saved as a plain dict (its checkpoint's or ``result.json``'s
        ``config["disc"]``): lists back to tuples; keys this version no longer has are
        dropped, so older run folders still load."""
        known = {f.name for f in fields(cls)}
        return cls(**{k: tuple(v) if isinstance(v, list) else v
                      for k, v in saved.items() if k in known})

    def gradient_steps(self, n_imitator: int) -> int:
        """Gradient steps per iteration for a rollout of ``n_imitator`` transitions."""
        return self.steps_per_iteration or max(
            1, math.ceil(self.epochs_per_iteration * n_imitator / self.batch_size))


#: the methods whose D starts from the domain's ``DomainSpec.method_disc`` (the study
#: tuned the paper's method only)
DOMAIN_TUNED_METHODS = ("proprio",)


def default_disc_config(env_id: str, method: str = "proprio", **options) -> DiscriminatorConfig:
    """The D a run of ``method`` on ``env_id`` gets when nothing is asked of it (the
    domain's ``method_disc`` over the paper's D for the paper's method, else the paper's
    D), with ``options`` (``DiscriminatorConfig`` fields) over it.

    Raises:
        TypeError: an option that is not a ``DiscriminatorConfig`` field.
    """
    from ifo_kit.domains import get_spec

    tuned = get_spec(env_id).method_disc if method in DOMAIN_TUNED_METHODS else {}
    return DiscriminatorConfig(**{**tuned, **options})


class StackDiscriminator(nn.Module):
    """CNN: (B, 4, 64, 64) uint8 stacks -> (B,) logits, high = imitator (Nature-DQN
    encoder with LeakyReLU(0.2), spectrally normalised under ``config.spectral_norm``)."""

    def __init__(self, config: DiscriminatorConfig | None = None, frames: int = 4):
        super().__init__()
        self.config = config or DiscriminatorConfig()
        wrap = (nn.utils.parametrizations.spectral_norm if self.config.spectral_norm
                else (lambda m: m))
        self.net = nature_cnn(frames, 1, self.config.channels, self.config.hidden,
                              activation=lambda: nn.LeakyReLU(0.2), wrap=wrap)

    #: uint8 (B, 4, 64, 64) array or tensor -> float tensor in [0, 1]
    to_input = staticmethod(to_unit_float)

    def forward(self, stacks) -> torch.Tensor:
        """Logits, shape (B,)."""
        return self.net(self.to_input(stacks)).squeeze(-1)

    def logits(self, stacks, batch_size: int = 1024) -> torch.Tensor:
        """Logits of any number of stacks, (B,), without gradients, in chunks."""
        return batched_inference(self, stacks, batch_size)

    def reward(self, stacks, batch_size: int = 1024) -> np.ndarray:
        """(B,) float32 r = -log D(x) (or -logit, or AMP's, per ``config.reward_form``)."""
        logits = self.logits(stacks, batch_size)
        return reward_from_logits(logits, self.config.reward_form).numpy().astype(np.float32)

    def prob_imitator(self, stacks, batch_size: int = 1024) -> np.ndarray:
        """D(x) = P(imitator | x), shape (B,) (under least squares sigmoid(-d): a verdict
        (< 0.5 = expert), not a probability)."""
        return torch.sigmoid(self.logits(stacks, batch_size)).numpy()


def discriminator_loss(logits_expert: torch.Tensor, logits_imitator: torch.Tensor,
                       loss_form: str = "logistic") -> torch.Tensor:
    """-(E_imitator[log D] + E_expert[log(1 - D)]) from logits, numerically safe; under
    ``loss_form="least_squares"`` E_expert[(d - 1)^2] + E_imitator[(d + 1)^2], d = -logits."""
    if loss_form == "least_squares":
        return ((logits_expert + 1) ** 2).mean() + ((logits_imitator - 1) ** 2).mean()
    return (F.binary_cross_entropy_with_logits(logits_imitator, torch.full_like(
                logits_imitator, IMITATOR_LABEL))
            + F.binary_cross_entropy_with_logits(logits_expert, torch.full_like(
                logits_expert, EXPERT_LABEL)))


def discriminator_step(net, optimizer, expert: torch.Tensor, imitator: torch.Tensor,
                       gradient_penalty: float, generator: torch.Generator,
                       name: str = "discriminator",
                       loss_form: str = "logistic") -> tuple[float, float, float, float]:
    """One gradient step of ``net`` (batch -> logits) on a batch of each class (the loss
    ``loss_form`` of ``LOSSES``), plus ``gradient_penalty`` x (||grad logit(x_hat)|| - 1)^2
    on random interpolates x_hat, or under least squares AMP's ``gradient_penalty`` / 2 x
    ||grad_x d||^2 on the expert's batch.

    Returns:
        (loss, acc_expert, acc_imitator, penalty before its weight) of the step.
    Raises:
        FloatingPointError: the loss is NaN or infinite.
    """
    amp_penalty = bool(gradient_penalty) and loss_form == "least_squares"
    if amp_penalty:
        expert = expert.detach().requires_grad_(True)
    logits_e, logits_i = net(expert), net(imitator)
    loss = discriminator_loss(logits_e, logits_i, loss_form)
    penalty = torch.zeros(())
    if amp_penalty:   # ||grad d|| = ||grad logit||
        grad, = torch.autograd.grad(logits_e.sum(), expert, create_graph=True)
        penalty = grad.flatten(1).pow(2).sum(1).mean()
        loss = loss + gradient_penalty / 2 * penalty
    elif gradient_penalty:
        alpha = torch.rand(len(expert), *[1] * (expert.dim() - 1), generator=generator)
        mix = (alpha * expert + (1 - alpha) * imitator).requires_grad_(True)
        grad, = torch.autograd.grad(net(mix).sum(), mix, create_graph=True)
        penalty = ((grad.flatten(1).norm(dim=1) - 1) ** 2).mean()
        loss = loss + gradient_penalty * penalty
    if not torch.isfinite(loss):
        raise FloatingPointError(f"{name} loss became {loss.item()}")
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    optimizer.step()
    return (loss.item(), (logits_e < 0).float().mean().item(),
            (logits_i > 0).float().mean().item(), penalty.item())


def random_shift(images: torch.Tensor, pad: int, generator: torch.Generator) -> torch.Tensor:
    """Pad by ``pad`` (edge replicate) and crop back at a random offset, per sample."""
    n, _, h, w = images.shape
    padded = F.pad(images, (pad, pad, pad, pad), mode="replicate")
    dx = torch.randint(0, 2 * pad + 1, (n,), generator=generator)
    dy = torch.randint(0, 2 * pad + 1, (n,), generator=generator)
    rows = (torch.arange(h)[None, :] + dy[:, None])[:, None, :, None]
    cols = (torch.arange(w)[None, :] + dx[:, None])[:, None, None, :]
    batch = torch.arange(n)[:, None, None, None]
    channel = torch.arange(images.shape[1])[None, :, None, None]
    return padded[batch, channel, rows, cols]


def random_view(images: torch.Tensor, generator: torch.Generator, zoom: float = 0.2,
                shift: float = 0.125, brightness: float = 0.15,
                contrast: float = 0.3) -> torch.Tensor:
    """A random small change of viewpoint and lighting per sample.

    Args:
        images: (N, C, H, W) float in [0, 1]; the C frames of a sample share one change.
        zoom: scale factors from [1 - zoom, 1 + zoom] (>1 = closer).
        shift: translation as a fraction of the half-width (0.125 = 4 px at 64).
        brightness: offset from [-brightness, brightness] (image units).
        contrast: gain about the sample's mean, from [1 - contrast, 1 + contrast].
    Returns:
        (N, C, H, W) float in [0, 1]; borders repeat the edge.
    """
    n = images.shape[0]

    def uniform(half_width):
        return (torch.rand(n, generator=generator) * 2 - 1) * half_width

    scale = 1.0 + uniform(zoom)
    theta = torch.zeros(n, 2, 3)
    theta[:, 0, 0] = theta[:, 1, 1] = 1.0 / scale  # sampling grid shrinks = zoom in
    theta[:, 0, 2], theta[:, 1, 2] = uniform(shift), uniform(shift)
    grid = F.affine_grid(theta, list(images.shape), align_corners=False)
    warped = F.grid_sample(images, grid, mode="bilinear", padding_mode="border",
                           align_corners=False)
    mean = warped.mean(dim=(1, 2, 3), keepdim=True)
    gain = (1.0 + uniform(contrast)).view(n, 1, 1, 1)
    offset = uniform(brightness).view(n, 1, 1, 1)
    return ((warped - mean) * gain + mean + offset).clamp(0.0, 1.0)


class DiscriminatorTrainer:
    """Owns D, its optimiser, the optional replay and the training schedule.

    Args:
        expert_stacks: (N_e, 4, 64, 64) uint8, all stacks of the expert's videos.
        seed: seeds D's initialisation and the minibatch sampling.
    """

    def __init__(self, expert_stacks: np.ndarray, config: DiscriminatorConfig | None = None,
                 seed: int = 0):
        if expert_stacks.ndim != 4 or expert_stacks.dtype != np.uint8:
            raise ValueError(f"expert stacks must be (N, 4, H, W) uint8, got "
                             f"{expert_stacks.shape} {expert_stacks.dtype}")
        self.config = config or DiscriminatorConfig()
        torch.manual_seed(seed)
        self.model = StackDiscriminator(self.config, frames=expert_stacks.shape[1])
        self.optimizer = torch.optim.Adam(self.model.parameters(), lr=self.config.learning_rate)
        self.expert_stacks = torch.from_numpy(expert_stacks)
        self.rng = np.random.default_rng(seed)
        self.generator = torch.Generator().manual_seed(seed)
        self.replay: np.ndarray | None = None
        self._replay_count = 0

    def _augment(self, x: torch.Tensor) -> torch.Tensor:
        x = StackDiscriminator.to_input(x)
        if self.config.random_shift:
            x = random_shift(x, self.config.random_shift, self.generator)
        if self.config.view_augment:
            x = random_view(x, self.generator)
        return x

    def _imitator_batch(self, imitator: np.ndarray, size: int) -> np.ndarray:
        if self.replay is None or self._replay_count == 0:
            return imitator[self.rng.integers(len(imitator), size=size)]
        half = size // 2
        fresh = imitator[self.rng.integers(len(imitator), size=size - half)]
        old = self.replay[self.rng.integers(min(self._replay_count, len(self.replay)), size=half)]
        return np.concatenate([fresh, old])

    def _remember(self, imitator: np.ndarray) -> None:
        if not self.config.replay_size:
            return
        if self.replay is None:
            self.replay = np.empty((self.config.replay_size, *imitator.shape[1:]), np.uint8)
        index = (self._replay_count + np.arange(len(imitator))) % self.config.replay_size
        self.replay[index] = imitator
        self._replay_count += len(imitator)

    def update(self, imitator_stacks: np.ndarray, steps: int | None = None) -> dict:
        """``steps`` gradient steps on the latest imitator stacks against expert stacks.

        Returns:
            mean ``loss``, ``acc_expert`` (share with output < 0: D < 0.5, or d > 0),
            ``acc_imitator`` (output > 0), ``grad_penalty``.
        Raises:
            FloatingPointError: if the loss becomes NaN or infinite.
        """
        b = self.config.batch_size
        if steps is None:
            steps = self.config.gradient_steps(len(imitator_stacks))
        stats = {"loss": 0.0, "acc_expert": 0.0, "acc_imitator": 0.0, "grad_penalty": 0.0}
        self.model.train()
        for _ in range(steps):
            expert = self._augment(self.expert_stacks[
                torch.from_numpy(self.rng.integers(len(self.expert_stacks), size=b))])
            imitator = self._augment(torch.from_numpy(self._imitator_batch(imitator_stacks, b)))
            step = discriminator_step(self.model, self.optimizer, expert, imitator,
                                      self.config.gradient_penalty, self.generator,
                                      loss_form=self.config.loss)
            for key, value in zip(stats, step):
                stats[key] += value / steps
        self._remember(imitator_stacks)
        self.model.eval()
        return stats

    def state_dict(self) -> dict:
        return {"model": self.model.state_dict(), "optimizer": self.optimizer.state_dict(),
                "rng": self.rng.bit_generator.state, "generator": self.generator.get_state(),
                "replay": self.replay, "replay_count": self._replay_count}

    def load_state_dict(self, state: dict) -> None:
        self.model.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.rng.bit_generator.state = state["rng"]
        self.generator.set_state(state["generator"])
        self.replay, self._replay_count = state["replay"], state["replay_count"]


@torch.no_grad()
def evaluate_discriminator(model: StackDiscriminator, expert_stacks: np.ndarray,
                           imitator_stacks: np.ndarray) -> dict:
    """Held-out loss (``model.config.loss``) and accuracies: expert counted right when
    D < 0.5 (output < 0), imitator when D > 0.5."""
    model.eval()
    logits_e, logits_i = model.logits(expert_stacks), model.logits(imitator_stacks)
    return {"loss": discriminator_loss(logits_e, logits_i, model.config.loss).item(),
            "acc_expert": (logits_e < 0).float().mean().item(),
            "acc_imitator": (logits_i > 0).float().mean().item()}


def saliency(model: StackDiscriminator, stacks: np.ndarray) -> np.ndarray:
    """|d logit / d pixel|, (B, 4, 64, 64) float32: which pixels move D's verdict most."""
    model.eval()
    x = StackDiscriminator.to_input(stacks).requires_grad_(True)
    model(x).sum().backward()
    return x.grad.abs().numpy()
