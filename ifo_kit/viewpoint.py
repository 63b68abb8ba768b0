"""Viewpoint mismatch: what D's reward is worth when the expert was filmed from elsewhere.

The paper's method compares the imitator's video with the expert's, so it assumes both
were filmed by the same camera. This module measures what a change of camera (azimuth,
elevation, distance) or of the robot's colour does to that comparison, *before* any RL:

1. Film the expert from the changed view ``B``: these are D's expert stacks.
2. Film a random policy from the imitator's own view ``A``: D's imitator stacks, as in
   the first iteration of Algorithm 1.
3. Train D on them, then show it two held-out videos filmed from ``A``: the expert itself
   on new episodes (a *perfect imitator*, the behaviour the imitator should be paid for),
   and the random policy on new episodes.

Two numbers per run, on the perfect imitator's stacks (higher is better for both):

* ``called_expert``: the fraction D calls expert (``D < 0.5``). Matched view: near 1.
* ``reward_margin``: mean reward ``-log D`` of the perfect imitator minus that of the
  random policy (nats per step). It is the signal PPO climbs; near 0 or below it means D
  pays for the camera, not for the behaviour.

The remedy measured beside it is ``DiscriminatorConfig(view_augment=True)``: small random
changes of zoom, position, brightness and contrast of every training stack, so that D
cannot use small differences of view and lighting (:func:`ifo_kit.discriminator.random_view`).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np
import pandas as pd

#: The camera changes of the study, as overrides of the domain's camera
#: (``make_env(camera=...)``); ``"matched"`` films the expert as the imitator is filmed.
VIEWS = {
    "matched": None,
    "colour": {"robot_rgb": (1.0, 1.0, 1.0)},
    "distance": {"distance": 3.5},
    "elevation": {"elevation": -30.0},
    "azimuth": {"azimuth": 60.0},
    "all": {"azimuth": 60.0, "elevation": -25.0, "distance": 3.2,
            "robot_rgb": (1.0, 1.0, 1.0)},
}

COLUMNS = ("env_id", "view", "view_augment", "seed", "d_steps", "expert_episodes",
           "called_expert", "reward_margin", "train_acc_expert", "train_acc_imitator",
           "seconds")


@dataclasses.dataclass(frozen=True)
class StudySize:
    """How much video and training each run of the study gets.

    Attributes:
        expert_episodes: expert episodes filmed from the changed view (D's expert class).
        random_episodes: random-policy episodes filmed from the imitator's view for
            training (a Hopper random episode lasts about 20 steps).
        test_expert_episodes: held-out expert episodes from the imitator's view.
        test_random_episodes: held-out random-policy episodes from the imitator's view.
        d_steps: gradient steps of D.
    """

    expert_episodes: int = 4
    random_episodes: int = 200
    test_expert_episodes: int = 2
    test_random_episodes: int = 100
    d_steps: int = 1500


#: the study's size per profile: the quick one runs in about a minute
SIZES = {"quick": StudySize(expert_episodes=2, random_episodes=60, test_expert_episodes=1,
                            test_random_episodes=30, d_steps=300),
         "full": StudySize(d_steps=800), "paper": StudySize()}

#: the study the kit ships (``python -m ifo_kit.viewpoint``, full size, seeds 0-2)
SHIPPED_STUDY = Path(__file__).resolve().parent / "results" / "viewpoint_discriminator.csv"


def _stacks(policy, env_id: str, episodes: int, seed: int, camera) -> np.ndarray:
    """(N, 4, 64, 64) uint8 stacks of ``policy``'s video from ``camera``."""
    from ifo_kit.demos import record_demos

    demos = record_demos(policy, env_id, episodes, seed=seed, progress=False, camera=camera)
    return demos.video_only().stacks()


def margin_of(model, perfect: np.ndarray, random: np.ndarray) -> dict:
    """``called_expert`` and ``reward_margin`` (see the module doc) of a trained D.

    Args:
        perfect: (N, 4, 64, 64) uint8 stacks of the expert filmed from the imitator's view.
        random: (M, 4, 64, 64) uint8 stacks of the random policy, same view.
    """
    prob = model.prob_imitator(perfect)
    return {"called_expert": float((prob < 0.5).mean()),
            "reward_margin": float(model.reward(perfect).mean() - model.reward(random).mean())}


def run_study(env_id: str = "Hopper-v5", views=("matched", "all"), augment=(False, True),
              seeds=(0,), size: StudySize | str = "quick", expert=None,
              progress: bool = True) -> pd.DataFrame:
    """Train one D per (seed, view, augment) and measure it; one row each (``COLUMNS``).

    The imitator-view videos (training and held-out) are filmed once per seed and shared
    by every view, so the views differ only in how the expert was filmed.

    Args:
        views: names in :data:`VIEWS`.
        augment: values of ``view_augment`` to try.
        size: a :class:`StudySize` or a profile name (:data:`SIZES`).
        expert: the policy to film; default the shipped expert of ``env_id``.
    """
    import gymnasium as gym
    from tqdm.auto import tqdm

    from ifo_kit.discriminator import DiscriminatorConfig, DiscriminatorTrainer
    from ifo_kit.evaluation import RandomPolicy
    from ifo_kit.experts import load_expert

    unknown = sorted(set(views) - set(VIEWS))
    if unknown:
        raise ValueError(f"unknown view(s) {unknown}; choose from {sorted(VIEWS)}")
    size = SIZES[size] if isinstance(size, str) else size
    expert = expert if expert is not None else load_expert(env_id)
    rows = []
    jobs = [(s, v, a) for s in seeds for v in views for a in augment]
    bar = tqdm(jobs, desc="viewpoint study", disable=not progress)
    filmed = {}
    for seed, view, aug in bar:
        if seed not in filmed:  # disjoint episode seeds: train, held-out, per class
            probe = gym.make(env_id)
            random_policy = RandomPolicy(probe.action_space, seed=seed)
            probe.close()
            base = 1_000_000 * (seed + 1)
            filmed[seed] = {
                "train_random": _stacks(random_policy, env_id, size.random_episodes, base, None),
                "perfect": _stacks(expert, env_id, size.test_expert_episodes, base + 10_000, None),
                "test_random": _stacks(random_policy, env_id, size.test_random_episodes,
                                       base + 20_000, None)}
        data = filmed[seed]
        key = (seed, view)
        if key not in filmed:
            filmed[key] = _stacks(expert, env_id, size.expert_episodes,
                                  1_000_000 * (seed + 1) + 30_000, VIEWS[view])
        start = time.time()
        trainer = DiscriminatorTrainer(filmed[key], DiscriminatorConfig(view_augment=aug),
                                       seed=seed)
        stats = trainer.update(data["train_random"], steps=size.d_steps)
        rows.append({"env_id": env_id, "view": view, "view_augment": bool(aug), "seed": seed,
                     "d_steps": size.d_steps, "expert_episodes": size.expert_episodes,
                     **margin_of(trainer.model, data["perfect"], data["test_random"]),
                     "train_acc_expert": stats["acc_expert"],
                     "train_acc_imitator": stats["acc_imitator"],
                     "seconds": round(time.time() - start, 1)})
    return pd.DataFrame(rows, columns=list(COLUMNS))


def summarize(study: pd.DataFrame) -> pd.DataFrame:
    """Mean and standard error over seeds of each (view, view_augment)."""
    grouped = study.groupby(["view", "view_augment"], sort=False)
    out = grouped[["called_expert", "reward_margin"]].agg(["mean", "sem", "count"])
    out.columns = [f"{a}_{b}" for a, b in out.columns]
    return out.reset_index()


def main(argv=None) -> None:
    """``python -m ifo_kit.viewpoint``: the study, one seed at a time, appended to a CSV
    (a finished seed is never rerun, so an interrupted study resumes)."""
    import torch

    from ifo_kit.runs import atomic_write_text

    parser = argparse.ArgumentParser(prog="python -m ifo_kit.viewpoint", description=__doc__.split("\n")[0])
    parser.add_argument("--env", default="Hopper-v5")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--views", nargs="+", default=list(VIEWS), choices=list(VIEWS))
    parser.add_argument("--size", default="full", choices=sorted(SIZES))
    parser.add_argument("--out", default=str(SHIPPED_STUDY))
    args = parser.parse_args(argv)
    torch.set_num_threads(1)  # one small CNN: more threads only contend
    out = Path(args.out)
    done = pd.read_csv(out) if out.exists() else pd.DataFrame(columns=list(COLUMNS))
    for seed in args.seeds:
        if seed in set(done["seed"].astype(int)):
            continue
        rows = run_study(args.env, views=args.views, seeds=(seed,), size=args.size)
        done = pd.concat([done, rows], ignore_index=True) if len(done) else rows
        atomic_write_text(out, done.to_csv(index=False))
        print(summarize(done).to_string(index=False), flush=True)


if __name__ == "__main__":
    main()
