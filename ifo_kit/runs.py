"""Plumbing every layer imports and that imports no method: the run config, the result
record, RNG state, checkpoints, and the lock that gives a run folder to one process.

A run folder belongs to one run: :func:`run_identity` is stored in its checkpoint and
:func:`check_same_run` refuses to resume a different one (only ``steps`` may grow).
Checkpoints hold tensors and plain data only, read with ``torch.load(weights_only=True)``.
Atomic writes live in :mod:`ifo_kit.files` (re-exported here).
"""

from __future__ import annotations

import hashlib
import json
import os
import random
import re
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ifo_kit.discriminator import DiscriminatorConfig
from ifo_kit.files import (atomic_write, atomic_write_json, atomic_write_text,  # noqa: F401
                           remove_stale_temp_files)

#: ``ImitationConfig.control``: None (the method), two survival controls, the ceiling
CONTROLS = (None, "random-video", "constant-reward", "task-reward")

#: the methods the task-reward control runs (an MLP over the state: PPO and SAC)
TASK_REWARD_METHODS = ("proprio", "proprio-sac")

#: the controls that train no discriminator
CONTROLS_WITHOUT_D = ("constant-reward", "task-reward")

#: the methods that can space their stack's frames (only the paper's D reads the stack)
STACK_STRIDE_METHODS = ("proprio",)


@dataclass
class ImitationConfig:
    """Everything that defines an imitation run besides the demos.

    Attributes:
        env_id: domain.
        method: one of ``ifo_kit.methods.METHODS``; "proprio" is the paper's method.
        steps: env steps of imitation.
        seed: seeds PPO, D, the envs, torch, numpy and Python's ``random``.
        disc: the discriminator; ``None`` = ``discriminator.default_disc_config(env_id,
            method)``, resolved when the config is made.
        ppo_overrides: keyword arguments over the domain table's imitation PPO settings.
        scale_rewards: divide learned rewards by a running std of their discounted return.
        fixed_horizon: remove early termination, so survival is not rewarded by itself.
        control: None (the method), "random-video" (D against a random policy's video),
            "constant-reward" (no D; sign: ``rewards.constant_reward_sign``) or
            "task-reward" (the env's reward, no D: the learner's ceiling;
            ``TASK_REWARD_METHODS`` only).
        eval_episodes: deterministic evaluation episodes at the end.
        curve_episodes: deterministic episodes per learning-curve point.
        curve_points: about how many learning-curve points per run.
        method_options: settings of one method (each method documents its keys).
        stop_at_normalized_return: end at the first curve point at or above this score.
        render_substeps: frames rendered per control step (``envs.RenderSubsteps``); the
            demos must be recorded with the same value.
        stack_stride: control steps between the frames of D's stack
            (``envs.stack_offsets``); ``STACK_STRIDE_METHODS`` only.
    """

    env_id: str
    method: str = "proprio"
    steps: int = 60_000
    seed: int = 0
    disc: DiscriminatorConfig | None = None
    ppo_overrides: dict = field(default_factory=dict)
    scale_rewards: bool = True
    fixed_horizon: bool = False
    control: str | None = None
    eval_episodes: int = 20
    curve_episodes: int = 3
    curve_points: int = 20
    stop_at_normalized_return: float | None = None
    method_options: dict = field(default_factory=dict)
    render_substeps: int = 1
    stack_stride: int = 1

    def __post_init__(self):
        if self.disc is None:
            from ifo_kit.discriminator import default_disc_config

            self.disc = default_disc_config(self.env_id, self.method)


def config_dict(config: ImitationConfig) -> dict:
    """The config as plain JSON data (nested dataclasses become dicts)."""
    return json.loads(json.dumps(asdict(config), default=str))


def safe_score(env_id: str, returns):
    """Normalised score, or NaN for a domain without reference returns."""
    from ifo_kit.evaluation import normalized_score

    try:
        return normalized_score(env_id, returns)
    except KeyError:
        return np.full(np.shape(returns), np.nan) if np.ndim(returns) else float("nan")


def result_record(config: ImitationConfig, n_demos: int, profile: str, evaluation,
                  env_steps: int, iterations: int, wall_seconds: float,
                  learning_curve: list, **extra) -> dict:
    """The ``result.json`` record every method writes (schema in ``ifo_kit.train``);
    pass ``expert=demo_expert(demos)`` and ``expert_camera=demo_camera(demos)``."""
    scores = np.asarray(safe_score(config.env_id, evaluation.returns))
    return {
        "env_id": config.env_id, "method": config.method, "n_demos": n_demos,
        "seed": config.seed, "profile": profile, "control": config.control,
        "fixed_horizon": config.fixed_horizon,
        "normalized_score": float(scores.mean()),
        "normalized_score_stderr": float(scores.std(ddof=1) / np.sqrt(len(scores)))
        if len(scores) > 1 else 0.0,
        "return_mean": evaluation.mean, "return_stderr": evaluation.stderr,
        "eval_episodes": evaluation.n_episodes,
        "eval_terminated_fraction": evaluation.terminated_fraction,
        "env_steps": int(env_steps),
        "iterations": iterations, "wall_seconds": round(wall_seconds, 1),
        "learning_curve": learning_curve, "config": config_dict(config), **extra,
    }


def demo_expert(demos) -> str:
    """The fingerprint of the expert that made ``demos``; "" when unknown."""
    expert = getattr(demos, "expert", None)
    if expert is None:
        expert = (getattr(demos, "meta", None) or {}).get("expert", "")
    return str(expert or "")


def demo_camera(demos) -> dict | None:
    """The camera that filmed ``demos`` when it was not the domain's, else ``None``."""
    camera = getattr(demos, "camera", None)
    if camera is None:
        camera = (getattr(demos, "meta", None) or {}).get("camera")
    return camera or None


#: the lock file of a run folder (held with ``flock``)
RUN_LOCK = "run.lock"


class RunFolderBusy(ValueError):
    """Another live process holds the run folder."""


_HELD: set[Path] = set()


@contextmanager
def hold_run_folder(out_dir: str | os.PathLike, create: bool = True) -> Iterator[Path]:
    """Hold ``out_dir`` for this process (an exclusive ``flock`` on ``out_dir/run.lock``,
    released by the kernel however the process ends) for the body of the ``with`` block.

    Nested holds in one process are no-ops; with ``create=False`` a missing folder is
    left uncreated and unheld.

    Raises:
        RunFolderBusy: another process holds it; the message names that process.
    """
    import fcntl
    import sys

    out_dir = Path(out_dir)
    if not create and not out_dir.exists():
        yield out_dir
        return
    out_dir.mkdir(parents=True, exist_ok=True)
    if out_dir.resolve() in _HELD:
        yield out_dir
        return
    path = out_dir / RUN_LOCK
    handle = open(path, "a+")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.seek(0)
        holder = handle.read().strip() or "another process"
        handle.close()
        raise RunFolderBusy(f"run folder {out_dir} is in use by {holder}: wait for it to "
                            "finish (rerun the same command then to resume) or choose "
                            "another out_dir") from None
    try:
        handle.seek(0)
        handle.truncate()
        handle.write(f"pid {os.getpid()} ({' '.join(sys.argv)[:200]})\n")
        handle.flush()
        _HELD.add(out_dir.resolve())
        yield out_dir
    finally:
        _HELD.discard(out_dir.resolve())
        handle.close()   # closing releases the lock


def run_folder_holder(out_dir: str | os.PathLike) -> str | None:
    """Who holds ``out_dir`` (its lock file's line, "pid N (command)") while that process
    lives, else ``None``. Read without taking the lock, so it never makes a worker pass
    the folder over; a dead holder's pid that a new process has reused reads as held."""
    try:
        line = (Path(out_dir) / RUN_LOCK).read_text().strip()
        pid = int(line.split()[1])
    except (OSError, IndexError, ValueError):
        return None
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return None
    except PermissionError:   # alive, another user's
        pass
    return line


def rng_state() -> dict:
    """The global RNG states of Python, numpy and torch, as plain data and tensors."""
    import torch

    name, keys, position, has_gauss, cached_gaussian = np.random.get_state()
    return {"python": random.getstate(),
            "numpy": {"name": name, "keys": keys.tolist(), "position": int(position),
                      "has_gauss": int(has_gauss), "cached_gaussian": float(cached_gaussian)},
            "torch": torch.get_rng_state()}


def set_rng_state(state: dict) -> None:
    """Restore what :func:`rng_state` returned."""
    import torch

    random.setstate(_as_tuples(state["python"]))
    numpy = state["numpy"]
    np.random.set_state((numpy["name"], np.asarray(numpy["keys"], dtype=np.uint32),
                         numpy["position"], numpy["has_gauss"], numpy["cached_gaussian"]))
    torch.set_rng_state(state["torch"])


@contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """Run the block with ``n`` torch CPU threads, then restore the caller's count (a
    seed repeats a run only at the same thread count)."""
    import torch

    if int(n) < 1:
        raise ValueError(f"threads must be >= 1, got {n}")
    before = torch.get_num_threads()
    torch.set_num_threads(int(n))
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _as_tuples(value):
    """Lists back to the tuples ``random.setstate`` insists on."""
    return tuple(_as_tuples(v) for v in value) if isinstance(value, (list, tuple)) else value


#: config fields that change only the final evaluation
EVALUATION_ONLY = ("eval_episodes",)


def video_digest(demos) -> str:
    """SHA-256 (hex) of a demo set's video: every episode's frames, shapes and dtype."""
    digest = hashlib.sha256()
    for video in demos.videos:
        video = np.ascontiguousarray(video)
        digest.update(f"{video.dtype}{video.shape}".encode())
        digest.update(video.tobytes())
    return digest.hexdigest()


def run_identity(config: ImitationConfig, demos) -> dict:
    """What defines a run, flattened (``{"config.disc.hidden": 256, ..., "n_demos": 2,
    "demo_video_sha256": "..."}``)."""
    identity = _flatten(config_dict(config), "config.")
    identity["n_demos"] = int(demos.n_episodes)
    identity["demo_video_sha256"] = video_digest(demos)
    return identity


def _flatten(mapping: dict, prefix: str) -> dict:
    flat = {}
    for key, value in mapping.items():
        if isinstance(value, dict) and value:
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[prefix + key] = value
    return flat


def _short(value):
    """A digest shortened for a message; anything else as it is."""
    return value[:12] if isinstance(value, str) and len(value) == 64 else value


def check_same_run(saved: dict, current: dict, path) -> None:
    """Refuse (ValueError) to resume ``path`` if ``saved`` and ``current`` differ anywhere
    but a grown ``steps`` or an evaluation-only setting."""
    ignored = {"config.steps", *(f"config.{key}" for key in EVALUATION_ONLY)}
    differing = sorted(key for key in saved.keys() | current.keys()
                       if key not in ignored and saved.get(key) != current.get(key))
    if differing:
        def settings(identity):
            return ", ".join(f"{key.removeprefix('config.')}={_short(identity.get(key))!r}"
                             for key in differing)

        raise ValueError(f"{path} belongs to a run with {settings(saved)} (this run: "
                         f"{settings(current)}); only "
                         f"steps may grow and {', '.join(EVALUATION_ONLY)} may differ: use "
                         "another out_dir")
    if saved["config.steps"] > current["config.steps"]:
        raise ValueError(f"{path} is of a run of {saved['config.steps']} steps; asked for "
                         f"{current['config.steps']}: steps may only grow")


class CheckpointError(ValueError):
    """A checkpoint file that cannot be read (truncated, empty, not a checkpoint)."""


def plain_data(value):
    """``value`` with numpy arrays as tensors and numpy scalars as Python scalars.

    Raises:
        TypeError: for anything but tensors, numbers, strings, None and containers of them.
    """
    import torch

    if isinstance(value, dict):
        return {key: plain_data(v) for key, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(plain_data(v) for v in value)
    if isinstance(value, np.ndarray):
        return torch.from_numpy(value.copy())
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, (bool, int, float, str, torch.Tensor)):
        return value
    raise TypeError(f"a checkpoint holds tensors and plain data only, not "
                    f"{type(value).__name__}")


def save_checkpoint(path: str | os.PathLike, state: dict) -> Path:
    """``torch.save`` :func:`plain_data` of ``state`` atomically."""
    import torch

    state = plain_data(state)
    return atomic_write(path, lambda tmp: torch.save(state, tmp))


def load_checkpoint(path: str | os.PathLike, required: tuple[str, ...] = ()) -> dict:
    """Read a checkpoint written by :func:`save_checkpoint` (``weights_only=True``).

    Raises:
        CheckpointError: the file is truncated, empty, not a checkpoint, or lacks one of
            the ``required`` keys.
    """
    import torch

    path = Path(path)
    advice = (f"delete {path} to start the run afresh (or its whole folder), or use "
              "another out_dir")
    try:
        state = torch.load(path, weights_only=True, map_location="cpu")
    except Exception as error:  # torch raises RuntimeError, EOFError, UnpicklingError, ...
        raise CheckpointError(f"{path} is not a readable checkpoint "
                              f"({_load_failure(error)}): {advice}") from None
    missing = [key for key in required if not isinstance(state, dict) or key not in state]
    if missing:
        raise CheckpointError(f"{path} is not a checkpoint of this kit (no "
                              f"{', '.join(missing)}): {advice}")
    return state


def _load_failure(error: Exception) -> str:
    """A short reason for a failed ``torch.load``."""
    text = re.sub(r"\x1b\[[0-9;]*m", "", str(error)).strip()
    if isinstance(error, EOFError) or "failed finding central directory" in text:
        return "empty or truncated"
    if "Weights only load failed" in text:
        return ("it holds pickled Python objects, which are never loaded: a checkpoint of "
                "an older version of the kit, or not a checkpoint")
    return (text.splitlines()[0][:100] if text else type(error).__name__)
