"""Video demonstrations: record, save, load, validate.

A :class:`DemoSet` holds, per episode, the 64x64 grayscale frames ``o_0 .. o_T`` and the
true return; the expert's states and actions only under ``demos.privileged`` (video-only
methods get ``demos.video_only()``, which has none).

On-disk format, version 1 (``.npz``): ``header`` (uint8 JSON bytes: ``format``,
``version``, ``env_id``, ``seed``, ``n_episodes``, ``frame_shape``, ``lengths`` (T per
episode), ``sha256`` of every other array, optional ``frames_per_step`` k and ``meta``),
``frames`` (sum(k T_i + 1), 64, 64) uint8, ``returns`` (n_episodes,) float64, ``states``
(sum(T_i + 1), obs_dim) float64 and ``actions`` (sum(T_i), act_dim) float32. Saves are
atomic; loading reads plain arrays only and reports a damaged file as a
:class:`DemoFormatError` naming the file and the reason.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ifo_kit.runs import atomic_write

FORMAT_NAME = "ifo-kit-demos"
FORMAT_VERSION = 1
_ARRAYS = ("frames", "returns", "states", "actions")


class DemoFormatError(ValueError):
    """A demo file is corrupt, truncated, of another version, or inconsistent."""


@dataclass
class PrivilegedData:
    """The expert's proprioceptive states (T + 1, obs_dim) float64 and actions (T,
    act_dim) float32 per episode: *not* video, for the oracle baselines and diagnostics."""

    states: list[np.ndarray]
    actions: list[np.ndarray]


@dataclass
class VideoDemos:
    """What a video-only method may see: frames and nothing else about the expert.

    Attributes:
        videos: per episode, (k T + 1, 64, 64) uint8 frames o_0 .. o_{kT}.
        frames_per_step: k, frames rendered per control step (``envs.RenderSubsteps``).
        expert: the fingerprint of the expert filmed ("" when unknown; provenance).
        camera: the camera as ``dataclasses.asdict`` of a ``CameraSpec`` when it was not
            the domain's, else ``None`` (provenance).
    """

    env_id: str
    videos: list[np.ndarray]
    frames_per_step: int = 1
    expert: str = ""
    camera: dict | None = None

    @property
    def n_episodes(self) -> int:
        return len(self.videos)

    def stacks(self, stride: int = 1) -> np.ndarray:
        """All discriminator stacks, (sum T_i, 4, 64, 64) uint8: with k frames per step,
        those ending at each control step's last frame; ``stride`` as
        ``make_env(stack_stride=...)`` (one frame per step only)."""
        from ifo_kit.envs import frame_stacks

        k = self.frames_per_step
        if stride != 1 and k != 1:
            raise ValueError(f"a stack stride needs one frame per control step; these "
                             f"demos have {k}")
        return np.concatenate([frame_stacks(v, stride)[k - 1::k] for v in self.videos])


@dataclass
class DemoSet:
    """Expert demonstrations of one domain: ``videos`` (T + 1, 64, 64) uint8 per episode
    (k T + 1 with ``frames_per_step`` k), ``returns`` (n_episodes,), ``privileged``
    (:class:`PrivilegedData`); episode i was reset with ``seed + i``."""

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
        return VideoDemos(self.env_id, list(self.videos), self.frames_per_step,
                          str(self.meta.get("expert", "")), self.meta.get("camera"))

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
            path = (path.with_suffix(path.suffix + ".npz") if path.suffix
                    else path.with_suffix(".npz"))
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

        def write(tmp: Path) -> None:
            with open(tmp, "wb") as handle:  # a file object: NumPy adds no suffix
                np.savez_compressed(handle, **arrays)

        return atomic_write(path, write)


def _digest(array: np.ndarray) -> str:
    array = np.ascontiguousarray(array)
    return hashlib.sha256(str(array.dtype).encode() + str(array.shape).encode()
                          + array.tobytes()).hexdigest()


#: header fields every version-1 file has, with their JSON types
_HEADER_FIELDS = {"format": str, "version": int, "env_id": str, "n_episodes": int,
                  "frame_shape": list, "lengths": list, "sha256": dict}


def _open_error(path: Path) -> OSError | None:
    """The error for a path that is not a readable file, or ``None``."""
    if not path.exists():
        return FileNotFoundError(f"demo file {path} does not exist")
    if path.is_dir():
        return IsADirectoryError(f"{path} is a directory, not a demo file (pass the .npz "
                                 "file written by DemoSet.save)")
    if not os.access(path, os.R_OK):
        return PermissionError(f"demo file {path} is not readable (permission denied)")
    return None


def _read_npz(path: Path, fail) -> tuple[dict, dict]:
    """(header, arrays) of a demo file; ``fail(reason)`` for anything else (NumPy's own
    messages are not passed on: some advise pickle loading)."""
    with open(path, "rb") as handle:
        magic = handle.read(6)
    if magic.startswith(b"\x93NUMPY"):
        fail("a plain .npy array, not an ifo-kit .npz demo file")
    if not magic.startswith(b"PK"):
        fail("not a NumPy .npz archive (corrupt, or another kind of file)")
    try:
        with np.load(path, allow_pickle=False) as npz:
            missing = {"header", *_ARRAYS} - set(npz.files)
            if missing:
                fail(f"not an ifo-kit demo file (missing arrays {sorted(missing)})")
            raw_header = npz["header"]
            arrays = {k: npz[k] for k in _ARRAYS}
    except DemoFormatError:
        raise
    except ValueError as exc:
        if "pickle" in str(exc) or "bject arrays" in str(exc):
            fail("holds Python objects (pickled data), which the kit never loads")
        fail("corrupt or truncated (an array in the archive is damaged)")
    except zlib.error:
        fail("corrupt or truncated (damaged compressed data)")
    except (zipfile.BadZipFile, EOFError, OSError, KeyError) as exc:
        fail(f"corrupt or truncated ({type(exc).__name__} while reading the archive)")
    if raw_header.dtype != np.uint8:
        fail(f"corrupt header (dtype {raw_header.dtype}, expected uint8 JSON bytes)")
    try:
        header = json.loads(raw_header.tobytes().decode())
    except (UnicodeDecodeError, json.JSONDecodeError):
        fail("corrupt header (not UTF-8 JSON)")
    return header, arrays


def _check_header(header, fail) -> None:
    """Every field of a version-1 header present with its type; ``fail`` if not."""
    if not isinstance(header, dict):
        fail(f"corrupt header (a JSON {type(header).__name__}, not an object)")
    if header.get("format") != FORMAT_NAME:
        fail(f"format {header.get('format')!r}, expected {FORMAT_NAME!r}")
    if header.get("version") != FORMAT_VERSION:
        fail(f"format version {header.get('version')!r}; this kit reads version "
             f"{FORMAT_VERSION} (record the demos again with this kit)")
    missing = sorted(k for k in _HEADER_FIELDS if k not in header)
    if missing:
        fail(f"header lacks field(s) {missing}")
    for key, kind in _HEADER_FIELDS.items():
        if not isinstance(header[key], kind) or isinstance(header[key], bool):
            fail(f"header field {key!r} is {type(header[key]).__name__}, expected {kind.__name__}")
    if not all(isinstance(n, int) and not isinstance(n, bool) for n in header["lengths"]):
        fail("header field 'lengths' must hold integers")
    if not all(isinstance(n, int) for n in header["frame_shape"]):
        fail("header field 'frame_shape' must hold integers")
    k = header.get("frames_per_step", 1)
    if not isinstance(k, int) or k < 1:
        fail(f"header field 'frames_per_step' is {k!r}, expected a positive integer")


def load_demos(path: str | os.PathLike, env_id: str | None = None) -> DemoSet:
    """Load and validate a demo file written by :meth:`DemoSet.save` (plain arrays only).

    Args:
        env_id: if given, the file must be of this domain.

    Raises:
        FileNotFoundError, IsADirectoryError, PermissionError: the path cannot be read.
        DemoFormatError: ``"<path>: <one-line reason>"`` for a corrupt, truncated or
            foreign file, a bad header, another version, a checksum, shape or dtype that
            does not match, or another domain than ``env_id``.
    """
    path = Path(path)
    error = _open_error(path)
    if error is not None:
        raise error

    def fail(problem: str):
        raise DemoFormatError(f"{path}: {problem}")

    header, arrays = _read_npz(path, fail)
    _check_header(header, fail)
    if env_id is not None and header["env_id"] != env_id:
        fail(f"demos of {header['env_id']!r}, but {env_id!r} was asked for")
    for name, array in arrays.items():
        if _digest(array) != header["sha256"].get(name):
            fail(f"checksum mismatch in array {name!r} (the file was modified or damaged)")
    lengths = header["lengths"]
    n_episodes = header["n_episodes"]
    k = header.get("frames_per_step", 1)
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
    seed = header.get("seed", 0)
    meta = header.get("meta", {})
    return DemoSet(header["env_id"], videos, arrays["returns"], privileged,
                   int(seed) if isinstance(seed, int) else 0,
                   meta if isinstance(meta, dict) else {}, k)


def record_demos(expert, env_id: str, n_episodes: int, seed: int = 0,
                 deterministic: bool = True, progress: bool = True,
                 render_substeps: int = 1, camera=None) -> DemoSet:
    """Run ``expert`` (``predict(obs, deterministic)`` over raw observations) for
    ``n_episodes`` and record its video, return, states and actions.

    Args:
        seed: episode i is reset with ``seed + i``.
        render_substeps: frames rendered per control step (``make_env``).
        camera: ``make_env(camera=...)``; recorded in ``meta["camera"]``.

    Returns:
        a :class:`DemoSet`.
    """
    from tqdm.auto import tqdm

    from ifo_kit.envs import make_env

    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    env = make_env(env_id, render_substeps=render_substeps, camera=camera)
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
    meta = {}
    fingerprint = getattr(expert, "fingerprint", None)
    if isinstance(fingerprint, str):
        meta["expert"] = fingerprint
    if camera is not None:
        meta["camera"] = json.loads(json.dumps(dataclasses.asdict(env.get_wrapper_attr("camera"))))
    env.close()
    return DemoSet(env_id, videos, np.asarray(returns), PrivilegedData(states, actions), seed,
                   meta=meta, frames_per_step=render_substeps)
