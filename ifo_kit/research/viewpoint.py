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

Two remedies are measured beside it (:data:`REMEDIES`): ``DiscriminatorConfig(view_augment=True)``,
small random changes of zoom, position, brightness and contrast of every training stack
(:func:`ifo_kit.discriminator.random_view`); and filming the imitator's own video from a
random camera per episode (:func:`random_camera`), so that no camera belongs to one class
only. For the second the perfect imitator is filmed from random cameras too, as the
imitator would be.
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

#: what is done against the mismatch: nothing; augment D's input over small changes of
#: view and lighting (``DiscriminatorConfig.view_augment``); or film the imitator's own
#: video (D's imitator class, and the video it is rewarded on) from a random camera per
#: episode drawn from :data:`CAMERA_RANGE` (the learner owns its renderer).
REMEDIES = ("none", "view_augment", "random_imitator_camera")

#: the range of the imitator's random cameras: it must contain the expert's camera, which
#: is all a user has to know about it (here: within 45 degrees of a side view, 5-35
#: degrees from above, 2-4 m away, any light robot colour)
CAMERA_RANGE = {"azimuth": (45.0, 135.0), "elevation": (-35.0, -5.0), "distance": (2.0, 4.0),
                "robot_rgb": (0.4, 1.0)}

COLUMNS = ("env_id", "view", "remedy", "seed", "d_steps", "expert_episodes",
           "called_expert", "reward_margin", "train_acc_expert", "train_acc_imitator",
           "seconds")


@dataclasses.dataclass(frozen=True)
class StudySize:
    """How much video and training each run of the study gets.

    Attributes:
        expert_episodes: expert episodes filmed from the changed view (D's expert class).
        random_episodes: random-policy episodes filmed from the imitator's view for
            training (a random Hopper episode lasts 23 steps on average).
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

#: the study the kit ships (``python -m ifo_kit.research.viewpoint``, full size, seeds 0-2)
SHIPPED_STUDY = Path(__file__).resolve().parent.parent / "results" / "viewpoint_discriminator.csv"


def _stacks(policy, env_id: str, episodes: int, seed: int, camera) -> np.ndarray:
    """(N, 4, 64, 64) uint8 stacks of ``policy``'s video from ``camera``."""
    from ifo_kit.demos import record_demos

    demos = record_demos(policy, env_id, episodes, seed=seed, progress=False, camera=camera)
    return demos.video_only().stacks()


def random_camera(rng: np.random.Generator) -> dict:
    """One camera drawn uniformly from :data:`CAMERA_RANGE` (a ``make_env`` override)."""
    camera = {key: float(rng.uniform(*CAMERA_RANGE[key]))
              for key in ("azimuth", "elevation", "distance")}
    camera["robot_rgb"] = tuple(float(v) for v in rng.uniform(*CAMERA_RANGE["robot_rgb"], 3))
    return camera


def _stacks_random_cameras(policy, env_id: str, episodes: int, seed: int) -> np.ndarray:
    """Like :func:`_stacks`, each episode filmed from its own :func:`random_camera`."""
    rng = np.random.default_rng(seed)
    return np.concatenate([_stacks(policy, env_id, 1, seed + i, random_camera(rng))
                           for i in range(episodes)])


def margin_of(model, perfect: np.ndarray, random: np.ndarray) -> dict:
    """``called_expert`` and ``reward_margin`` (see the module doc) of a trained D.

    Args:
        perfect: (N, 4, 64, 64) uint8 stacks of the expert filmed from the imitator's view.
        random: (M, 4, 64, 64) uint8 stacks of the random policy, same view.
    """
    prob = model.prob_imitator(perfect)
    return {"called_expert": float((prob < 0.5).mean()),
            "reward_margin": float(model.reward(perfect).mean() - model.reward(random).mean())}


def run_study(env_id: str = "Hopper-v5", views=("matched", "all"),
              remedies=("none", "view_augment"), seeds=(0,), size: StudySize | str = "quick",
              expert=None, progress: bool = True) -> pd.DataFrame:
    """Train one D per (seed, view, remedy) and measure it; one row each (``COLUMNS``).

    The imitator's videos (training and held-out) are filmed once per seed (and once more
    from random cameras for ``"random_imitator_camera"``) and shared by every view, so the
    views differ only in how the expert was filmed.

    Args:
        views: names in :data:`VIEWS`.
        remedies: names in :data:`REMEDIES`.
        size: a :class:`StudySize` or a profile name (:data:`SIZES`).
        expert: the policy to film; default the shipped expert of ``env_id``.
    """
    import gymnasium as gym
    from tqdm.auto import tqdm

    from ifo_kit.discriminator import DiscriminatorConfig, DiscriminatorTrainer
    from ifo_kit.evaluation import RandomPolicy
    from ifo_kit.experts import load_expert

    for given, known, what in ((views, VIEWS, "view"), (remedies, REMEDIES, "remedy")):
        unknown = sorted(set(given) - set(known))
        if unknown:
            raise ValueError(f"unknown {what}(s) {unknown}; choose from {sorted(known)}")
    size = SIZES[size] if isinstance(size, str) else size
    expert = expert if expert is not None else load_expert(env_id)
    rows, filmed = [], {}

    def imitator_side(seed: int, randomised: bool) -> dict:
        """The imitator-camera videos of one seed: disjoint episode seeds per use."""
        if (seed, randomised) not in filmed:
            probe = gym.make(env_id)
            random_policy = RandomPolicy(probe.action_space, seed=seed)
            probe.close()
            base = 1_000_000 * (seed + 1)
            film = (_stacks_random_cameras if randomised
                    else lambda p, e, n, s: _stacks(p, e, n, s, None))
            filmed[(seed, randomised)] = {
                "train_random": film(random_policy, env_id, size.random_episodes, base),
                "perfect": film(expert, env_id, size.test_expert_episodes, base + 10_000),
                "test_random": film(random_policy, env_id, size.test_random_episodes,
                                    base + 20_000)}
        return filmed[(seed, randomised)]

    jobs = [(s, v, r) for s in seeds for v in views for r in remedies]
    for seed, view, remedy in tqdm(jobs, desc="viewpoint study", disable=not progress):
        data = imitator_side(seed, remedy == "random_imitator_camera")
        if (seed, view) not in filmed:
            filmed[(seed, view)] = _stacks(expert, env_id, size.expert_episodes,
                                           1_000_000 * (seed + 1) + 30_000, VIEWS[view])
        start = time.time()
        config = DiscriminatorConfig(view_augment=remedy == "view_augment")
        trainer = DiscriminatorTrainer(filmed[(seed, view)], config, seed=seed)
        stats = trainer.update(data["train_random"], steps=size.d_steps)
        rows.append({"env_id": env_id, "view": view, "remedy": remedy, "seed": seed,
                     "d_steps": size.d_steps, "expert_episodes": size.expert_episodes,
                     **margin_of(trainer.model, data["perfect"], data["test_random"]),
                     "train_acc_expert": stats["acc_expert"],
                     "train_acc_imitator": stats["acc_imitator"],
                     "seconds": round(time.time() - start, 1)})
    return pd.DataFrame(rows, columns=list(COLUMNS))


def summarize(study: pd.DataFrame) -> pd.DataFrame:
    """Mean and standard error over seeds of each (view, remedy)."""
    grouped = study.groupby(["view", "remedy"], sort=False)
    out = grouped[["called_expert", "reward_margin"]].agg(["mean", "sem", "count"])
    out.columns = [f"{a}_{b}" for a, b in out.columns]
    return out.reset_index()


def main(argv=None) -> None:
    """``python -m ifo_kit.research.viewpoint``: the study, one (seed, remedy) at a time,
    appended to a CSV; those already in it are not rerun, so an interrupted study resumes."""
    import torch

    from ifo_kit.runs import atomic_write_text

    parser = argparse.ArgumentParser(prog="python -m ifo_kit.research.viewpoint",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--env", default="Hopper-v5")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--views", nargs="+", default=list(VIEWS), choices=list(VIEWS))
    parser.add_argument("--remedies", nargs="+", default=list(REMEDIES), choices=REMEDIES)
    parser.add_argument("--size", default="full", choices=sorted(SIZES))
    parser.add_argument("--out", default=str(SHIPPED_STUDY))
    args = parser.parse_args(argv)
    torch.set_num_threads(1)  # one small CNN: more threads only contend
    out = Path(args.out)
    done = pd.read_csv(out) if out.exists() else pd.DataFrame(columns=list(COLUMNS))
    finished = set(zip(done["seed"].astype(int), done["remedy"]))
    for seed in args.seeds:
        for remedy in args.remedies:
            if (seed, remedy) in finished:
                continue
            rows = run_study(args.env, views=args.views, remedies=(remedy,), seeds=(seed,),
                             size=args.size)
            done = pd.concat([done, rows], ignore_index=True) if len(done) else rows
            atomic_write_text(out, done.to_csv(index=False))
            print(summarize(done).to_string(index=False), flush=True)


if __name__ == "__main__":
    main()
