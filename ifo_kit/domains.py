"""One table of per-domain settings: camera, expert hyperparameters, budgets per profile.

Every module reads its per-domain numbers from here; ids outside the table get
:func:`default_spec`. Profiles: ``quick`` (minutes; the notebooks and CI), ``full``
(reproduces the shipped experts and the README's results), ``paper`` (the paper's 1000
evaluation episodes). Why each domain's settings: ``docs/implementation_notes.md``.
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
        track_body: body whose subtree centre of mass the camera follows; ``None`` = fixed.
        lookat: fixed look-at point (m), used when ``track_body`` is ``None``.
        distance: camera distance from the look-at point (m).
        elevation: degrees; negative looks down.
        azimuth: degrees; 90 looks along +y (a side view of motion along x).
        robot_rgb: RGB in [0, 1] for every geom but the floor (appearance only);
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
        camera: the 64x64 camera.
        ppo: SB3 PPO keyword arguments of the expert.
        policy_kwargs: SB3 ``policy_kwargs`` as plain data (``activation`` is a name).
        expert_steps, imitation_steps, eval_episodes: per profile.
        fixed_horizon_kwargs: ``gym.make`` kwargs that remove early termination.
        imitation_ppo: the imitator's PPO arguments that differ from ``ppo``.
        expert_seed: the seed of the shipped expert.
        lesson_steps: the comparison grid's env steps per run ("lesson budget").
        episode_end: one of :data:`EPISODE_ENDS` (``"failure"``: longer is better,
            ``"goal"``: shorter is better, ``"time_limit"``); sets the sign of the
            constant-reward control.
        method_disc: ``DiscriminatorConfig`` fields over the paper's D for the paper's
            method on this domain (``{}`` = the paper's D).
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
#: CleanRL's continuous-action PPO defaults (lr 3e-4 annealed to 0)
_CLEANRL_PPO = dict(batch_size=64, n_steps=2048, gamma=0.99, learning_rate="lin_3e-4",
                    ent_coef=0.0, clip_range=0.2, n_epochs=10, gae_lambda=0.95,
                    max_grad_norm=0.5, vf_coef=0.5)

DOMAINS: dict[str, DomainSpec] = {
    "MountainCarContinuous-v0": DomainSpec(
        env_id="MountainCarContinuous-v0",
        camera=CameraSpec(track_body=None),  # the kit's own 2-D renderer
        ppo=dict(batch_size=256, n_steps=8, gamma=0.9999, learning_rate=7.77e-05,
                 ent_coef=0.00429, clip_range=0.1, n_epochs=10, gae_lambda=0.9,
                 max_grad_norm=5, vf_coef=0.19, use_sde=True),
        policy_kwargs={"log_std_init": -3.29, "ortho_init": False},
        imitation_ppo={"n_steps": 512},
        expert_steps={"quick": 20_000, "full": 20_000, "paper": 20_000},
        imitation_steps={"quick": 20_000, "full": 200_000, "paper": 200_000},
        expert_seed=1,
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
        imitation_ppo={"n_steps": 512},
        expert_steps={"quick": 50_000, "full": 150_000, "paper": 150_000},
        imitation_steps={"quick": 60_000, "full": 100_000, "paper": 200_000},
        lesson_steps=30_000,
        episode_end="failure",  # the pole falls
    ),
    "InvertedDoublePendulum-v5": DomainSpec(
        env_id="InvertedDoublePendulum-v5",
        camera=CameraSpec(track_body=None, lookat=(0.0, 0.0, 0.55), distance=2.4,
                          elevation=0.0),
        ppo=dict(_CLEANRL_PPO),
        imitation_ppo={"n_steps": 512},
        expert_steps={"quick": 50_000, "full": 1_000_000, "paper": 1_000_000},
        episode_end="failure",  # the poles fall
    ),
    "Hopper-v5": DomainSpec(
        env_id="Hopper-v5",
        camera=CameraSpec(track_body=1, distance=2.5, elevation=-10.0),
        ppo=dict(_CLEANRL_PPO),
        expert_steps={"quick": 50_000, "full": 1_200_000, "paper": 1_200_000},
        fixed_horizon_kwargs={"terminate_when_unhealthy": False},
        episode_end="failure",  # unhealthy: it falls
    ),
    "Walker2d-v5": DomainSpec(
        env_id="Walker2d-v5",
        camera=CameraSpec(track_body=1, distance=2.5, elevation=-10.0),
        ppo=dict(_CLEANRL_PPO),
        expert_steps={"quick": 50_000, "full": 3_000_000, "paper": 3_000_000},
        fixed_horizon_kwargs={"terminate_when_unhealthy": False},
        episode_end="failure",  # unhealthy: it falls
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
