"""Video demonstrations: record, save, load, validate.

A :class:`DemoSet` holds, per episode, the 64x64 grayscale frames ``o_0 .. o_T`` and the
true return. The expert's states and actions are kept too, for the oracle baselines and
diagnostics, but only under ``demos.privileged``; video-only methods receive
``demos.video_only()``, which has no such attribute at all.

On-disk format, version 1 (``.npz``, a zip of NumPy arrays)
------------------------------------------------------------
``header``  uint8 bytes of a JSON object: ``format`` = "ifo-kit-demos", ``version`` = 1,
            ``env_id``, ``seed``, ``n_episodes``, ``frame_shape`` = [64, 64],
            ``lengths`` (T per episode), ``sha256`` of every other array, and
            ``frames_per_step`` (optional, default 1): frames rendered per control step.
``frames``  (sum(k T_i + 1), 64, 64) uint8, the episodes' frames concatenated
            (k = ``frames_per_step``).
``returns`` (n_episodes,) float64 true returns.
``states``  (sum(T_i + 1), obs_dim) float64 privileged proprioceptive states.
``actions`` (sum(T_i), act_dim) float32 privileged expert actions.

Writes go to a temporary file in the same folder, are fsynced, then renamed over the
target, so an interrupted save never leaves a half-written file under the real name.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

FORMAT_NAME = "ifo-kit-demos"
FORMAT_VERSION = 1
_ARRAYS = ("frames", "returns", "states", "actions")


class DemoFormatError(ValueError):
    """A demo file is corrupt, truncated, of another version, or inconsistent."""


@dataclass
class PrivilegedData:
    """The expert's proprioceptive states and actions: *not* video. Only the oracle
    baselines (GAIL, state-only GAIfO) and diagnostics may read these.

    Attributes:
        states: per episode, (T + 1, obs_dim) float64.
        actions: per episode, (T, act_dim) float32.
    """

    states: list[np.ndarray]
    actions: list[np.ndarray]


@dataclass
class VideoDemos:
    """What a video-only method may see: frames and nothing else about the expert.

    Attributes:
        env_id: the domain.
        videos: per episode, (k T + 1, 64, 64) uint8 frames o_0 .. o_{kT}.
        frames_per_step: k, frames rendered per control step (``envs.RenderSubsteps``).
    """

    env_id: str
    videos: list[np.ndarray]
    frames_per_step: int = 1

    @property
    def n_episodes(self) -> int:
        return len(self.videos)

    def stacks(self) -> np.ndarray:
        """All discriminator stacks, one per control step, (sum T_i, 4, 64, 64) uint8
        (see ``envs.frame_stacks``): with k frames per step, the stacks that end at each
        control step's last frame, as the imitator's ``info["frame_stack"]``."""
        from ifo_kit.envs import frame_stacks

        k = self.frames_per_step
        return np.concatenate([frame_stacks(v)[k - 1::k] for v in self.videos])


@dataclass
class DemoSet:
    """Expert demonstrations of one domain.

    Attributes:
        env_id: the domain.
        videos: per episode, (T + 1, 64, 64) uint8 frames.
        returns: (n_episodes,) true undiscounted returns.
        privileged: states and actions (see :class:`PrivilegedData`).
        seed: episode i was reset with ``seed + i``.
        frames_per_step: frames rendered per control step (videos are then k T + 1 long).
    """

    env_id: str
    videos: list[np.ndarray]
    returns: np.ndarray
    privileged: PrivilegedData
    seed: int = 0
    meta: dict = field(default_factory=dict)
    frames_per_step: int = 1

    @property
    def n_episodes(self) -> int:
        return len(self.videos)

    @property
    def lengths(self) -> list[int]:
        """Control steps T per episode."""
        return [(len(v) - 1) // self.frames_per_step for v in self.videos]

    def video_only(self) -> VideoDemos:
        return VideoDemos(self.env_id, list(self.videos), self.frames_per_step)

    def subset(self, n_episodes: int) -> DemoSet:
        """The first ``n_episodes`` episodes."""
        if not 1 <= n_episodes <= self.n_episodes:
            raise ValueError(f"asked for {n_episodes} demos, have {self.n_episodes}")
        return DemoSet(self.env_id, self.videos[:n_episodes], self.returns[:n_episodes],
                       PrivilegedData(self.privileged.states[:n_episodes],
                                      self.privileged.actions[:n_episodes]),
                       self.seed, dict(self.meta), self.frames_per_step)

    def save(self, path: str | os.PathLike) -> Path:
        """Write the versioned ``.npz`` format atomically; returns the path written."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_suffix(path.suffix + ".npz") if path.suffix else path.with_suffix(".npz")
        arrays = {
            "frames": np.concatenate(self.videos).astype(np.uint8),
            "returns": np.asarray(self.returns, dtype=np.float64),
            "states": np.concatenate(self.privileged.states).astype(np.float64),
            "actions": np.concatenate(self.privileged.actions).astype(np.float32),
        }
        header = {"format": FORMAT_NAME, "version": FORMAT_VERSION, "env_id": self.env_id,
                  "seed": self.seed, "n_episodes": self.n_episodes,
                  "frame_shape": list(self.videos[0].shape[1:]), "lengths": self.lengths,
                  "frames_per_step": self.frames_per_step,
                  "meta": self.meta,
                  "sha256": {k: _digest(v) for k, v in arrays.items()}}
        arrays["header"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        try:
            with open(tmp, "wb") as handle:
                np.savez_compressed(handle, **arrays)
                handle.flush()
                os.fsync(handle.fileno())
            os.replace(tmp, path)
        finally:
            if tmp.exists():
                tmp.unlink()
        return path


def _digest(array: np.ndarray) -> str:
    array = np.ascontiguousarray(array)
    return hashlib.sha256(str(array.dtype).encode() + str(array.shape).encode()
                          + array.tobytes()).hexdigest()


def load_demos(path: str | os.PathLike, env_id: str | None = None) -> DemoSet:
    """Load and validate a demo file written by :meth:`DemoSet.save`.

    Args:
        path: the ``.npz`` file.
        env_id: if given, the file must be of this domain.

    Raises:
        FileNotFoundError: no such file.
        DemoFormatError: corrupt or truncated file, wrong format or version, a checksum,
            shape or dtype that does not match, or another domain than ``env_id``.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"demo file {path} does not exist")

    def fail(problem: str):
        raise DemoFormatError(f"{path}: {problem}")

    try:
        with np.load(path, allow_pickle=False) as npz:
            missing = {"header", *_ARRAYS} - set(npz.files)
            if missing:
                fail(f"not an ifo-kit demo file (missing arrays {sorted(missing)})")
            header = json.loads(npz["header"].tobytes().decode())
            arrays = {k: npz[k] for k in _ARRAYS}
    except DemoFormatError:
        raise
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, io.UnsupportedOperation,
            json.JSONDecodeError, UnicodeDecodeError) as exc:
        fail(f"corrupt or truncated ({type(exc).__name__}: {exc})")

    if header.get("format") != FORMAT_NAME:
        fail(f"format {header.get('format')!r}, expected {FORMAT_NAME!r}")
    if header.get("version") != FORMAT_VERSION:
        fail(f"format version {header.get('version')!r}; this kit reads version "
             f"{FORMAT_VERSION} (record the demos again with this kit)")
    if env_id is not None and header["env_id"] != env_id:
        fail(f"demos of {header['env_id']!r}, but {env_id!r} was asked for")
    for name, array in arrays.items():
        if _digest(array) != header["sha256"].get(name):
            fail(f"checksum mismatch in array {name!r} (the file was modified or damaged)")
    lengths = [int(n) for n in header["lengths"]]
    n_episodes = header["n_episodes"]
    k = int(header.get("frames_per_step", 1))
    frames, states, actions = arrays["frames"], arrays["states"], arrays["actions"]
    expected = {
        "frames": ((k * sum(lengths) + n_episodes, *header["frame_shape"]), np.uint8),
        "returns": ((n_episodes,), np.float64),
        "states": ((sum(lengths) + n_episodes,), np.float64),
        "actions": ((sum(lengths),), np.float32),
    }
    for name, (shape, dtype) in expected.items():
        array = arrays[name]
        if array.dtype != dtype:
            fail(f"array {name!r} has dtype {array.dtype}, expected {dtype.__name__}")
        if array.shape[:len(shape)] != shape:
            fail(f"array {name!r} has shape {array.shape}, expected {shape}+")
    if len(lengths) != n_episodes or min(lengths, default=1) < 1:
        fail(f"episode lengths {lengths} do not match n_episodes={n_episodes}")
    frame_bounds = np.cumsum([0] + [k * n + 1 for n in lengths])
    state_bounds = np.cumsum([0] + [n + 1 for n in lengths])
    action_bounds = np.cumsum([0] + lengths)
    videos = [frames[a:b] for a, b in zip(frame_bounds[:-1], frame_bounds[1:])]
    privileged = PrivilegedData(
        [states[a:b] for a, b in zip(state_bounds[:-1], state_bounds[1:])],
        [actions[a:b] for a, b in zip(action_bounds[:-1], action_bounds[1:])])
    return DemoSet(header["env_id"], videos, arrays["returns"], privileged,
                   int(header.get("seed", 0)), header.get("meta", {}), k)


def record_demos(expert, env_id: str, n_episodes: int, seed: int = 0,
                 deterministic: bool = True, progress: bool = True,
                 render_substeps: int = 1) -> DemoSet:
    """Run ``expert`` for ``n_episodes`` and record its video, return, states and actions.

    Args:
        expert: anything with ``predict(obs, deterministic)`` over raw observations.
        env_id: the domain.
        seed: episode i is reset with ``seed + i``.
        render_substeps: frames rendered per control step (``make_env``).

    Returns:
        a :class:`DemoSet`; frames are those the kit's env renders (``make_env``).
    """
    from tqdm.auto import tqdm

    from ifo_kit.envs import make_env

    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    env = make_env(env_id, render_substeps=render_substeps)
    videos, returns, states, actions = [], [], [], []
    for episode in tqdm(range(n_episodes), desc=f"recording {env_id}", disable=not progress):
        obs, _ = env.reset(seed=seed + episode)
        frames, ep_states, ep_actions, total, done = [env.render()], [obs], [], 0.0, False
        while not done:
            action, _ = expert.predict(obs, deterministic=deterministic)
            obs, reward, terminated, truncated, info = env.step(action)
            if render_substeps == 1:
                frames.append(env.render())
            else:
                frames.extend(info["frames"])
            ep_states.append(obs)
            ep_actions.append(np.asarray(action, dtype=np.float32).reshape(-1))
            total += float(reward)
            done = terminated or truncated
        videos.append(np.stack(frames))
        states.append(np.asarray(ep_states, dtype=np.float64))
        actions.append(np.stack(ep_actions))
        returns.append(total)
    env.close()
    return DemoSet(env_id, videos, np.asarray(returns), PrivilegedData(states, actions), seed,
                   frames_per_step=render_substeps)
