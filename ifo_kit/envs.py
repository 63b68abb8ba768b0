"""Environments: proprioceptive observations, 64x64 grayscale video, frame stacks.

Frame convention (used everywhere in the kit): an episode of T transitions has T + 1
frames ``o_0 .. o_T``; ``o_0`` is rendered at ``reset()``, ``o_{t+1}`` right after the
t-th ``step()`` and before any auto-reset. Transition t is seen by the discriminator as
the (4, 64, 64) uint8 stack (o_{t-2}, o_{t-1}, o_t, o_{t+1}), indices below 0 clamped to
0 (t=0 -> (o_0, o_0, o_0, o_1)); a stack never spans two episodes. With a stack stride
k (``make_env(stack_stride=k)``) the frames are k control steps apart,
(o_{t+1-3k}, o_{t+1-2k}, o_{t+1-k}, o_{t+1}). :func:`frame_stacks` builds the stacks of a
saved episode, :class:`FrameCapture` the same stacks online.

The wrappers write ``info["frame"]``, ``"frame_index"``, ``"frame_stack"``, ``"frames"``
(:class:`RenderSubsteps`) and ``"state"``, ``"action"``, ``"next_state"``
(:class:`ProprioTransition`), all inside the env, before a VecEnv's auto-reset (who reads
which: ``docs/implementation_notes.md``, envs). ``render()`` returns a (64, 64) uint8
grayscale frame (no colour axis) from the domain's camera unless ``make_env(camera=...)``
overrides it; every wrapper records its constructor arguments, so
``gymnasium.make(env.spec)`` rebuilds a kit env.
"""

from __future__ import annotations

import dataclasses
import difflib
from collections import deque

import gymnasium as gym
import numpy as np

from ifo_kit.domains import PAPER_DOMAINS, CameraSpec, get_spec
from ifo_kit.rendering import FRAME_SIZE, make_frame_renderer

STACK = 4  #: frames per discriminator input
STACK_OFFSETS = np.array([-2, -1, 0, 1])  #: frame offsets of a stack relative to t


def stack_offsets(stride: int = 1) -> np.ndarray:
    """Frame offsets of transition t's stack relative to t, oldest first: (4,) int;
    ``stride`` = control steps between the frames (4 -> (-11, -7, -3, 1))."""
    if isinstance(stride, bool) or not isinstance(stride, (int, np.integer)) or stride < 1:
        raise ValueError(f"stack_stride must be a positive integer, got {stride!r}")
    return 1 + stride * (STACK_OFFSETS - 1)


#: what the kit can imitate, in words (for error messages)
SUPPORTED = ("gymnasium MuJoCo envs with continuous (Box) actions, e.g. "
             f"{', '.join(PAPER_DOMAINS[1:])}, and MountainCarContinuous-v0")


class GrayscaleVideo(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """``render()`` returns the current state as a (size, size) uint8 grayscale frame; the
    renderer is created at the first ``render()``.

    Args:
        env: a MuJoCo env or MountainCar(Continuous).
        camera: a ``CameraSpec`` or its fields as a dict; ``None`` = the domain's.
    """

    def __init__(self, env: gym.Env, size: int = FRAME_SIZE,
                 camera: CameraSpec | dict | None = None):
        if isinstance(camera, dict):  # as env.spec stores it: tuples became lists
            camera = CameraSpec(**_tuple_fields(camera))
        gym.utils.RecordConstructorArgs.__init__(
            self, size=size, camera=None if camera is None else dataclasses.asdict(camera))
        gym.Wrapper.__init__(self, env)
        self.size = size
        self.camera = camera
        self._renderer = None
        self.metadata = {**env.metadata, "render_modes": ["rgb_array"]}

    @property
    def render_mode(self) -> str:
        return "rgb_array"

    def render(self) -> np.ndarray:
        if self._renderer is None:
            camera = self.camera or get_spec(self.env.spec.id if self.env.spec else "").camera
            self._renderer = make_frame_renderer(self.env, camera, self.size)
        return self._renderer.render()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close()


class FrameCapture(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Records one frame per step into ``info``, inside the env, before vectorisation.

    ``reset()`` puts ``o_0`` in ``info["frame"]``; ``step()`` puts ``o_{t+1}`` in
    ``info["frame"]``, t+1 in ``info["frame_index"]`` and the transition's stack
    (:func:`stack_offsets`) in ``info["frame_stack"]``, so a VecEnv's auto-reset never
    leaks a reset frame into a terminal transition.
    """

    def __init__(self, env: gym.Env, stack_stride: int = 1):
        stack_offsets(stack_stride)  # validates
        gym.utils.RecordConstructorArgs.__init__(self, stack_stride=stack_stride)
        gym.Wrapper.__init__(self, env)
        self.stack_stride = stack_stride
        self._history: deque[np.ndarray] = deque(maxlen=(STACK - 1) * stack_stride)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        frame = self.env.render()
        self._history.clear()
        self._history.extend([frame] * self._history.maxlen)  # clamp-to-o_0 padding
        self._t = 0
        info["frame"] = frame
        info["frame_index"] = 0
        return obs, info

    def step(self, action):
        if not self._history:
            raise RuntimeError("FrameCapture.step() called before reset()")
        obs, reward, terminated, truncated, info = self.env.step(action)
        frame = self.env.render()
        self._t += 1
        info["frame"] = frame
        info["frame_index"] = self._t  # frame o_{t+1} is the episode's frame number t+1
        k = self.stack_stride
        info["frame_stack"] = np.stack([*list(self._history)[::k], frame])
        self._history.append(frame)
        return obs, reward, terminated, truncated, info


class RenderSubsteps(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """One control step = ``substeps`` rendered steps of an env whose physics step is
    ``substeps`` times shorter (``make_env(render_substeps=...)``), the action held.

    The reward is the mean of the inner rewards (the original reward wherever it is a
    rate); the step ends early at an inner termination. ``info`` is the last inner step's,
    plus ``info["frames"]`` (substeps, 64, 64) uint8; an episode ending within a control
    step repeats its last frame to fill it, as a recorded demo does.
    """

    def __init__(self, env: FrameCapture, substeps: int):
        gym.utils.RecordConstructorArgs.__init__(self, substeps=substeps)
        gym.Wrapper.__init__(self, env)
        self.substeps = substeps

    def step(self, action):
        frames, rewards = [], []
        for _ in range(self.substeps):
            obs, reward, terminated, truncated, info = self.env.step(action)
            frames.append(info["frame"])
            rewards.append(float(reward))
            if terminated or truncated:
                break
        missing = self.substeps - len(frames)
        if missing:  # pad as a saved demo is padded
            frames += [frames[-1]] * missing
            padded = np.concatenate([info["frame_stack"], info["frame_stack"][-1:].repeat(
                missing, axis=0)])
            info["frame_stack"] = padded[-STACK:]
            info["frame_index"] += missing
        info["frames"] = np.stack(frames)
        return obs, float(np.mean(rewards)), terminated, truncated, info


class PixelObservation(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Observation = the latest (4, 64, 64) uint8 frame stack ((o_0,) * 4 after a reset),
    for video-only policies; wraps a :class:`FrameCapture` env."""

    def __init__(self, env: FrameCapture):
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)
        self.observation_space = gym.spaces.Box(0, 255, (STACK, FRAME_SIZE, FRAME_SIZE),
                                                np.uint8)

    def reset(self, **kwargs):
        _, info = self.env.reset(**kwargs)
        return np.stack([info["frame"]] * STACK), info

    def step(self, action):
        _, reward, terminated, truncated, info = self.env.step(action)
        return info["frame_stack"], reward, terminated, truncated, info


class ProprioTransition(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Puts the privileged proprioceptive transition into ``info`` (for the oracle
    baselines): ``"state"`` s_t and ``"next_state"`` s_{t+1} (obs_dim,) float64 (the true
    last state at a terminal step), ``"action"`` a_t as executed (act_dim,) float32."""

    def __init__(self, env: gym.Env):
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._state = np.asarray(obs, dtype=np.float64).copy()
        return obs, info

    def step(self, action):
        if not hasattr(self, "_state"):
            raise RuntimeError("ProprioTransition.step() called before reset()")
        obs, reward, terminated, truncated, info = self.env.step(action)
        info["state"] = self._state
        info["action"] = np.asarray(action, dtype=np.float32).reshape(-1).copy()
        self._state = np.asarray(obs, dtype=np.float64).copy()
        info["next_state"] = self._state
        return obs, reward, terminated, truncated, info


OBSERVATIONS = ("state", "pixels")


def check_env_id(env_id: str) -> str:
    """``env_id`` if gymnasium has it, else a ValueError naming the closest registered id."""
    if env_id in gym.registry:
        return env_id
    close = difflib.get_close_matches(str(env_id), list(gym.registry), n=3, cutoff=0.5)
    hint = f"; did you mean {close[0]!r}?" if close else "; see gymnasium.pprint_registry()"
    raise ValueError(f"{env_id!r} is not a registered gymnasium env id{hint}")


def unsupported_reason(env: gym.Env) -> str | None:
    """Why the kit cannot imitate on ``env``, or ``None`` if it can."""
    base = env.unwrapped
    if not (hasattr(base, "model") or hasattr(base, "goal_position")):
        return "is neither a MuJoCo env nor MountainCar, so the kit cannot render it"
    if not isinstance(env.action_space, gym.spaces.Box):
        return f"has discrete actions ({env.action_space})"
    return None


def check_supported_env(env_id: str) -> str:
    """``env_id`` if the kit can imitate on it, else a ValueError (makes the env once)."""
    make_env(env_id).close()
    return env_id


def resolve_camera(env_id: str, camera: CameraSpec | dict | None) -> CameraSpec:
    """The camera of ``make_env(env_id, camera=camera)``: ``None`` = the domain's, a
    ``CameraSpec`` as given, a dict = the domain's camera with these fields replaced
    (e.g. ``{"azimuth": 135}``; ``lookat`` takes effect with ``track_body=None``)."""
    default = get_spec(env_id).camera
    if camera is None or isinstance(camera, CameraSpec):
        return camera or default
    if not isinstance(camera, dict):
        raise TypeError(f"camera must be a CameraSpec, a dict or None, got "
                        f"{type(camera).__name__}")
    fields = {f.name for f in dataclasses.fields(CameraSpec)}
    unknown = sorted(set(camera) - fields)
    if unknown:
        raise ValueError(f"unknown camera field(s) {unknown}; CameraSpec has {sorted(fields)}")
    return dataclasses.replace(default, **_tuple_fields(camera))


def _tuple_fields(camera: dict) -> dict:
    """``camera`` with its vector fields as float tuples (JSON gives lists)."""
    camera = dict(camera)
    for key in ("lookat", "robot_rgb"):
        if camera.get(key) is not None:
            camera[key] = tuple(float(v) for v in camera[key])
    return camera


def _make_base(env_id: str, gym_kwargs: dict) -> gym.Env:
    """``gym.make(env_id, **gym_kwargs)``, with one-line ValueErrors."""
    check_env_id(env_id)
    try:
        env = gym.make(env_id, **gym_kwargs)
    except gym.error.Error as exc:
        raise ValueError(f"cannot make env {env_id!r}: {exc}") from exc
    except TypeError as exc:
        raise ValueError(f"bad keyword for {env_id!r}: {exc}") from exc
    reason = unsupported_reason(env)
    if reason is not None:
        env.close()
        raise ValueError(f"{env_id!r} {reason}; the kit supports {SUPPORTED}")
    return env


def make_env(env_id: str, seed: int | None = None, *, capture: bool = False,
             observation: str = "state", transitions: bool = False,
             render_substeps: int = 1, camera: CameraSpec | dict | None = None,
             stack_stride: int = 1, **gym_kwargs) -> gym.Env:
    """A gymnasium env over the proprioceptive state with 64x64 grayscale ``render()``.

    Args:
        env_id: a gymnasium MuJoCo env with continuous actions, or MountainCarContinuous-v0.
        seed: seeds the first ``reset`` and the action space; ``None`` leaves them unseeded.
        capture: also record a frame per step into ``info`` (:class:`FrameCapture`).
        observation: "state" or "pixels" (the (4, 64, 64) frame stack; implies ``capture``).
        transitions: also put (s_t, a_t, s_{t+1}) into ``info`` (:class:`ProprioTransition`).
        render_substeps: frames per control step (:class:`RenderSubsteps`; implies
            ``capture``); must divide the env's ``frame_skip``.
        camera: :func:`resolve_camera`; MuJoCo envs only.
        stack_stride: control steps between a stack's frames (implies ``capture`` when not
            1); not with ``render_substeps``.
        **gym_kwargs: passed to ``gym.make``.

    Returns:
        the env; ``render()`` gives (64, 64) uint8.

    Raises:
        ValueError: an unknown id (naming the closest), an env the kit cannot render or
            with discrete actions, a bad keyword, option or camera field.
    """
    if observation not in OBSERVATIONS:
        raise ValueError(f"observation must be one of {OBSERVATIONS}, got {observation!r}")
    check_env_id(env_id)
    stack_offsets(stack_stride)  # validates
    if stack_stride != 1 and render_substeps != 1:
        raise ValueError("stack_stride spaces the stack's frames control steps apart and "
                         "render_substeps packs frames within a step: choose one, not both "
                         f"(got stack_stride={stack_stride}, render_substeps={render_substeps})")
    if render_substeps != 1:
        gym_kwargs = _substep_kwargs(env_id, render_substeps, gym_kwargs)
    env = _make_base(env_id, gym_kwargs)
    if camera is not None and not hasattr(env.unwrapped, "model"):
        env.close()
        raise ValueError(f"{env_id!r} is drawn by the kit's 2-D renderer, which has no "
                         "camera to move; camera= applies to MuJoCo envs")
    env = GrayscaleVideo(env, camera=None if camera is None else resolve_camera(env_id, camera))
    if capture or observation == "pixels" or render_substeps != 1 or stack_stride != 1:
        env = FrameCapture(env, stack_stride)
    if render_substeps != 1:
        env = RenderSubsteps(env, render_substeps)
    if transitions:
        env = ProprioTransition(env)
    if observation == "pixels":
        env = PixelObservation(env)
    if seed is not None:
        env.reset(seed=seed)
        env.action_space.seed(seed)
    return env


def _substep_kwargs(env_id: str, substeps: int, gym_kwargs: dict) -> dict:
    """``gym.make`` kwargs of :class:`RenderSubsteps`'s inner env (shorter physics step,
    longer time limit)."""
    if not isinstance(substeps, int) or substeps < 1:
        raise ValueError(f"render_substeps must be a positive int, got {substeps!r}")
    probe = gym.make(env_id, **gym_kwargs)
    frame_skip = getattr(probe.unwrapped, "frame_skip", None)
    limit = probe.spec.max_episode_steps if probe.spec else None
    probe.close()
    if frame_skip is None or frame_skip % substeps:
        divisors = [d for d in range(1, (frame_skip or 1) + 1) if (frame_skip or 1) % d == 0]
        raise ValueError(f"render_substeps={substeps} must divide {env_id}'s frame_skip "
                         f"({frame_skip}); possible values: {divisors}")
    kwargs = dict(gym_kwargs, frame_skip=frame_skip // substeps)
    if limit is not None:
        kwargs["max_episode_steps"] = limit * substeps
    return kwargs


def frame_stacks(frames: np.ndarray, stride: int = 1) -> np.ndarray:
    """The (T, 4, H, W) uint8 stacks of one episode's (T + 1, H, W) frames o_0 .. o_T:
    row t is (o_{t-2}, o_{t-1}, o_t, o_{t+1}) clamped at 0 (``stride``: :func:`stack_offsets`)."""
    offsets = stack_offsets(stride)
    frames = np.asarray(frames)
    if frames.ndim != 3 or len(frames) < 2:
        raise ValueError(f"frames must be (T+1, H, W) with T >= 1, got shape {frames.shape}")
    transitions = len(frames) - 1
    index = np.clip(np.arange(transitions)[:, None] + offsets[None, :], 0, None)
    return frames[index]
