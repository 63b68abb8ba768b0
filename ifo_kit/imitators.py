"""Shipped imitators: policies the kit's method learned from video, to watch and evaluate.

An imitator is stored like an expert under ``ifo_kit/imitators/<env id>/``, its
``meta.json`` saying how it was made (method, variant, demos, seed, env steps, score,
command). Imitators are *not* experts: nothing records demos from them.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
from pathlib import Path

import numpy as np

IMITATOR_DIR = Path(__file__).parent / "imitators"

#: what an imitator's meta.json must say
META_KEYS = ("env_id", "method", "variant", "n_demos", "seed", "env_steps",
             "normalized_score", "normalized_score_stderr", "return_mean", "eval_episodes",
             "eval_terminated_fraction", "command")


def shipped_imitators() -> list[str]:
    """The env ids with a shipped imitator."""
    return sorted(p.parent.name for p in IMITATOR_DIR.glob("*/policy.zip"))


def load_imitator(env_id: str):
    """The shipped imitator of ``env_id`` (an :class:`ifo_kit.experts.Expert`).

    Raises:
        FileNotFoundError: none is shipped for ``env_id`` (the message lists those that are).
    """
    from ifo_kit.experts import load_expert

    path = IMITATOR_DIR / env_id
    if not (path / "policy.zip").exists():
        raise FileNotFoundError(f"no imitator shipped for {env_id!r} (shipped: "
                                f"{', '.join(shipped_imitators()) or 'none'}); train one with "
                                "`python -m ifo_kit train` and load its policy/ folder with "
                                "load_expert(run_dir / 'policy')")
    return load_expert(path)


def install_imitator(run_dir: str | os.PathLike, command: str,
                     destination: str | os.PathLike = IMITATOR_DIR, note: str = "") -> Path:
    """Copy a finished run's policy into ``destination/<env id>/`` with its provenance.

    Args:
        run_dir: a ``python -m ifo_kit train`` folder with ``result.json`` and ``policy/``.
        command: the command line that made the run (written into meta.json).
        note: how the run was chosen, e.g. "the best seed of its arm".
    Returns:
        the imitator's folder.
    Raises:
        ValueError: the run is not finished.
    """
    from ifo_kit.results import variant_of
    from ifo_kit.runs import atomic_write, atomic_write_json

    run_dir = Path(run_dir)
    if not (run_dir / "result.json").exists() or not (run_dir / "policy" / "policy.zip").exists():
        raise ValueError(f"{run_dir} is not a finished run (needs result.json and policy/)")
    record = json.loads((run_dir / "result.json").read_text())
    target = Path(destination) / record["env_id"]
    target.mkdir(parents=True, exist_ok=True)
    for name in ("policy.zip", "obs_norm.npz"):
        source = run_dir / "policy" / name
        atomic_write(target / name, lambda tmp, source=source: shutil.copyfile(source, tmp))
    meta = {key: record.get(key) for key in META_KEYS if key in record}
    meta.update(variant=variant_of(record), command=command, expert=record.get("expert", ""),
                note=("an imitator: learned from the expert's video alone, not an expert. "
                      + note).strip())
    atomic_write_json(target / "meta.json", meta)
    return target


@dataclasses.dataclass
class SideBySide:
    """The first seconds of one episode per policy, from the same start state, placed
    left to right: ``frames`` uint8 (T, 64, 64 * n_policies) (every ``step``-th frame, cut
    to the shortest episode), ``fps`` (real-time playback rate) and each policy's true
    ``returns``."""

    frames: np.ndarray
    fps: int
    returns: tuple[float, ...]


def side_by_side(env_id: str, policies, seconds: float = 3.0, seed: int = 7,
                 max_fps: int = 25) -> SideBySide:
    """Run each policy (deterministic) for one episode reset with ``seed`` and put their
    videos side by side (show with ``show_video(clip.frames, fps=clip.fps)``).

    Args:
        seconds: simulated time to keep.
        max_fps: keep every ``ceil(1 / (dt * max_fps))``-th frame (real time in a small GIF).
    Raises:
        ValueError: no policy, or ``seconds`` or ``max_fps`` not positive.
    """
    from ifo_kit.demos import record_demos
    from ifo_kit.envs import make_env

    policies = list(policies)
    if not policies:
        raise ValueError("side_by_side needs at least one policy")
    if seconds <= 0 or max_fps <= 0:
        raise ValueError(f"seconds and max_fps must be > 0, got {seconds} and {max_fps}")
    env = make_env(env_id)
    dt = env.unwrapped.dt
    env.close()
    step = math.ceil(1.0 / (dt * max_fps) - 1e-9)
    runs = [record_demos(policy, env_id, 1, seed=seed, progress=False) for policy in policies]
    keep = min(int(round(seconds / dt)), *(len(run.videos[0]) for run in runs))
    frames = np.concatenate([run.videos[0][:keep:step] for run in runs], axis=2)
    return SideBySide(frames=frames, fps=max(1, round(1.0 / (dt * step))),
                      returns=tuple(float(run.returns[0]) for run in runs))
