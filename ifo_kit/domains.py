"""One table of per-domain settings: camera, expert hyperparameters, budgets per profile.

Every other module reads its per-domain numbers from here, so a new domain is one entry.
Ids outside the table (any gymnasium MuJoCo id) get :func:`default_spec`.

Profiles
--------
``quick``  minutes on a laptop; what the notebooks and CI run.
``full``   reproduces the shipped experts and the README's results.
``paper``  the paper's evaluation budget (1000 evaluation episodes).
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any

PROFILES = ("quick", "full", "paper")

#: how an episode can end before its time limit (``DomainSpec.episode_end``)
EPISODE_ENDS = ("failure", "goal", "time_limit")


@dataclasses.dataclass(frozen=True)
class CameraSpec:
    """Where the 64x64 camera looks, and the robot's colour as it films it.

    Attributes:
        track_body: body id whose subtree centre of mass the camera follows
            (MuJoCo ``mjCAMERA_TRACKING``); ``None`` for a fixed camera.
        lookat: fixed look-at point (m), used when ``track_body`` is ``None``.
        distance: camera distance from the look-at point (m).
        elevation: degrees; negative looks down.
        azimuth: degrees; 90 looks along +y, i.e. a side view of motion along x.
        robot_rgb: RGB in [0, 1] given to every geom but the floor, i.e. a change of
            appearance, not of viewpoint (rendering only; physics is untouched);
            ``None`` = the model's own colours.
    """

    track_body: int | None = 1
    lookat: tuple[float, float, float] = (0.0, 0.0, 0.0)
    distance: float = 2.5
    elevation: float = -10.0
    azimuth: float = 90.0
    robot_rgb: tuple[float, float, float] | None = None


@dataclasses.dataclass(frozen=True)
class DomainSpec:
    """Settings of one domain.

    Attributes:
        env_id: gymnasium id.
        camera: the 64x64 camera.
        ppo: Stable-Baselines3 PPO keyword arguments (RL-Zoo values carried onto -v5).
        policy_kwargs: SB3 ``policy_kwargs`` as plain data (``activation`` is a name).
        expert_steps: env steps of expert training per profile.
        imitation_steps: env steps of imitation per profile.
        eval_episodes: evaluation episodes per profile.
        fixed_horizon_kwargs: ``gym.make`` kwargs that remove early termination
            (``{}`` where the env has no such option).
        imitation_ppo: PPO keyword arguments of the imitator that differ from the
            expert's (``ppo``); e.g. longer rollouts so each discriminator update sees
            more of the imitator's video.
        expert_seed: the seed of the shipped expert.
        lesson_steps: the comparison grid's env steps per run ("lesson budget"): small
            enough that every method x 3 seeds finishes on a 2-core machine in a few days
            of compute (``python -m ifo_kit sweep --budget lesson``); the full-budget runs
            of the method are kept beside it.
        episode_end: how an episode ends before the time limit, one of
            :data:`EPISODE_ENDS`: ``"failure"`` (the agent falls: a longer episode is a
            better one), ``"goal"`` (the agent reaches the goal: a shorter episode is a
            better one), ``"time_limit"`` (never early). Sets the sign of the
            constant-reward control (``rewards.constant_reward_sign``).
        method_disc: the video discriminator's options for the paper's method
            (``proprio``) on this domain, as ``DiscriminatorConfig`` fields over its
            defaults (the paper's D); ``{}`` = the paper's D. Set only where the kit's
            discriminator study found a decided win over the paper's D on this domain
            (README); the other methods keep the paper's D
            (``discriminator.default_disc_config``).
    """

    env_id: str
    camera: CameraSpec = CameraSpec()
    ppo: dict[str, Any] = dataclasses.field(default_factory=dict)
    policy_kwargs: dict[str, Any] = dataclasses.field(default_factory=dict)
    expert_steps: dict[str, int] = dataclasses.field(
        default_factory=lambda: {"quick": 50_000, "full": 1_000_000, "paper": 1_000_000})
    imitation_steps: dict[str, int] = dataclasses.field(
        default_factory=lambda: {"quick": 60_000, "full": 1_000_000, "paper": 1_000_000})
    eval_episodes: dict[str, int] = dataclasses.field(
        default_factory=lambda: {"quick": 20, "full": 100, "paper": 1000})
    fixed_horizon_kwargs: dict[str, Any] = dataclasses.field(default_factory=dict)
    imitation_ppo: dict[str, Any] = dataclasses.field(default_factory=dict)
    expert_seed: int = 0
    lesson_steps: int = 200_000
    episode_end: str = "time_limit"
    method_disc: dict[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        if self.episode_end not in EPISODE_ENDS:
            raise ValueError(f"episode_end must be one of {EPISODE_ENDS}, got "
                             f"{self.episode_end!r}")

    def steps(self, kind: str, profile: str) -> int:
        """Env steps for ``kind`` in {"expert", "imitation"} under ``profile``."""
        table = {"expert": self.expert_steps, "imitation": self.imitation_steps}[kind]
        return table[check_profile(profile)]


_LOCOMOTION_POLICY = {"log_std_init": -2.0, "ortho_init": False, "activation": "relu",
                      "net_arch": {"pi": [256, 256], "vf": [256, 256]}}

DOMAINS: dict[str, DomainSpec] = {
    "MountainCarContinuous-v0": DomainSpec(
        env_id="MountainCarContinuous-v0",
        camera=CameraSpec(track_body=None),  # drawn by the kit's own 2-D renderer
        ppo=dict(batch_size=256, n_steps=8, gamma=0.9999, learning_rate=7.77e-05,
                 ent_coef=0.00429, clip_range=0.1, n_epochs=10, gae_lambda=0.9,
                 max_grad_norm=5, vf_coef=0.19, use_sde=True),
        policy_kwargs={"log_std_init": -3.29, "ortho_init": False},
        imitation_ppo={"n_steps": 512},
        expert_steps={"quick": 20_000, "full": 20_000, "paper": 20_000},
        imitation_steps={"quick": 20_000, "full": 200_000, "paper": 200_000},
        expert_seed=1,  # seed 0 never reached the goal in 20k steps (return -0.02)
        lesson_steps=100_000,
        episode_end="goal",  # the car reaches the flag
    ),
    "InvertedPendulum-v5": DomainSpec(
        env_id="InvertedPendulum-v5",
        camera=CameraSpec(track_body=None, lookat=(0.0, 0.0, 0.25), distance=1.6,
                          elevation=0.0),
        ppo=dict(batch_size=64, n_steps=32, gamma=0.999, learning_rate=2.22425e-4,
                 ent_coef=1.37976e-07, clip_range=0.4, n_epochs=5, gae_lambda=0.9,
                 max_grad_norm=0.3, vf_coef=0.19816),
        # The expert's 32-step rollouts would retrain D every 32 env steps; 512 keeps the
        # discriminator's share of the wall time small.
        imitation_ppo={"n_steps": 512},
        expert_steps={"quick": 50_000, "full": 150_000, "paper": 150_000},
        imitation_steps={"quick": 60_000, "full": 100_000, "paper": 200_000},
        # Every method and the constant-reward control reach the ceiling by 30k steps:
        # a longer budget adds compute, not information (the learning-speed figure does).
        lesson_steps=30_000,
        episode_end="failure",  # the pole falls
    ),
    "InvertedDoublePendulum-v5": DomainSpec(
        env_id="InvertedDoublePendulum-v5",
        # The gymnasium default view leaves the poles a few pixels tall: look at the
        # middle of the 1.2 m pole pair from close by instead.
        camera=CameraSpec(track_body=None, lookat=(0.0, 0.0, 0.55), distance=2.4,
                          elevation=0.0),
        # RL-Zoo's settings (batch 512, n_steps 128, lr 1.55e-4, ...) gave experts that fall
        # in some episodes (1.5M steps: 8962 +- 1783 over 50 episodes). CleanRL's
        # continuous-action defaults, as for Hopper and Walker2d, never fell at 1M steps.
        ppo=dict(batch_size=64, n_steps=2048, gamma=0.99, learning_rate="lin_3e-4",
                 ent_coef=0.0, clip_range=0.2, n_epochs=10, gae_lambda=0.95,
                 max_grad_norm=0.5, vf_coef=0.5),
        imitation_ppo={"n_steps": 512},
        expert_steps={"quick": 50_000, "full": 1_000_000, "paper": 1_000_000},
        episode_end="failure",  # the poles fall
    ),
    "Hopper-v5": DomainSpec(
        env_id="Hopper-v5",
        camera=CameraSpec(track_body=1, distance=2.5, elevation=-10.0),
        # RL-Zoo's Hopper settings (batch 32, n_steps 512, gamma 0.999, lr 9.8e-5, ...),
        # trained here on Hopper-v5 with seed 0, swung between standing still (return
        # ~1000) and falling for 700k steps. These are CleanRL's continuous-action
        # defaults (2048-step rollouts, 10 epochs of 64-sample minibatches, lr 3e-4
        # annealed to 0), which CleanRL reports at 2383 on Hopper-v4 after 1M steps.
        ppo=dict(batch_size=64, n_steps=2048, gamma=0.99, learning_rate="lin_3e-4",
                 ent_coef=0.0, clip_range=0.2, n_epochs=10, gae_lambda=0.95,
                 max_grad_norm=0.5, vf_coef=0.5),
        # Stopped at 1.2M steps, its checkpoint at that step is the shipped expert.
        expert_steps={"quick": 50_000, "full": 1_200_000, "paper": 1_200_000},
        fixed_horizon_kwargs={"terminate_when_unhealthy": False},
        episode_end="failure",  # unhealthy: it falls
    ),
    "Walker2d-v5": DomainSpec(
        env_id="Walker2d-v5",
        camera=CameraSpec(track_body=1, distance=2.5, elevation=-10.0),
        # RL-Zoo's Walker2d settings (batch 32, n_steps 512, lr 5.05e-5, 20 epochs), trained
        # here on Walker2d-v5 for 1M steps with seed 0, gave an expert of return 1342 (RL-Zoo
        # publishes ~3,500 on -v3). CleanRL's continuous-action defaults, as for Hopper,
        # trained for 3M steps with the learning rate annealed over the whole run.
        ppo=dict(batch_size=64, n_steps=2048, gamma=0.99, learning_rate="lin_3e-4",
                 ent_coef=0.0, clip_range=0.2, n_epochs=10, gae_lambda=0.95,
                 max_grad_norm=0.5, vf_coef=0.5),
        expert_steps={"quick": 50_000, "full": 3_000_000, "paper": 3_000_000},
        fixed_horizon_kwargs={"terminate_when_unhealthy": False},
        episode_end="failure",  # unhealthy: it falls
        # the Walker2d 1M study's decided win over the paper's D (10 seeds against 8,
        # mean lead +0.28, 95% CI [+0.06, +0.49]): DAC's gradient penalty, and half of
        # each D batch of imitator stacks drawn from the last 10,240 (older policies), so
        # D does not forget what the learner did before; -log D stays: its reward is
        # positive, so a fall never pays
        method_disc={"gradient_penalty": 10.0, "replay_size": 10240},
    ),
    "HalfCheetah-v5": DomainSpec(
        env_id="HalfCheetah-v5",
        camera=CameraSpec(track_body=1, distance=2.2, elevation=-10.0),
        ppo=dict(batch_size=64, n_steps=512, gamma=0.98, learning_rate=2.0633e-05,
                 ent_coef=0.000401762, clip_range=0.1, n_epochs=20, gae_lambda=0.92,
                 max_grad_norm=0.8, vf_coef=0.58096),
        policy_kwargs=_LOCOMOTION_POLICY,
        episode_end="time_limit",  # no termination: always 1000 steps
        # the discriminator study's one decided win over the paper's D (6 seeds each,
        # +0.12 [+0.06, +0.18]); its reward can be negative, which is safe only because
        # no episode here ends early (on Hopper the same form pays falling)
        method_disc={"random_shift": 4, "reward_form": "logit"},
    ),
}

#: The paper's six domains, in the paper's order.
PAPER_DOMAINS = tuple(DOMAINS)


def check_profile(profile: str) -> str:
    """Return ``profile`` if known, else raise a ValueError listing the known ones."""
    if profile not in PROFILES:
        raise ValueError(f"unknown profile {profile!r}; choose one of {PROFILES}")
    return profile


def current_profile(default: str = "quick") -> str:
    """The profile named by ``IFO_PROFILE`` (the one switch that shrinks every budget)."""
    return check_profile(os.environ.get("IFO_PROFILE", default))


def default_spec(env_id: str) -> DomainSpec:
    """Sensible settings for a gymnasium id outside the table: SB3 PPO defaults, a
    tracking side camera on body 1, 1M expert steps, episodes that end at the time limit
    only (set ``episode_end`` for a domain that ends on failure or at a goal)."""
    return DomainSpec(env_id=env_id, camera=CameraSpec(track_body=1, distance=3.0))


def get_spec(env_id: str) -> DomainSpec:
    """Settings for ``env_id``: the table's entry, else :func:`default_spec`."""
    if not isinstance(env_id, str) or not env_id:
        raise TypeError(f"env_id must be a non-empty gymnasium id string, got {env_id!r}")
    return DOMAINS.get(env_id) or default_spec(env_id)
