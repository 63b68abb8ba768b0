"""Environments: proprioceptive observations, 64x64 grayscale video, frame stacks.

Frame convention (used everywhere in the kit)
---------------------------------------------
An episode of T transitions has T + 1 frames ``o_0 .. o_T``: ``o_0`` is rendered at
``reset()``, ``o_{t+1}`` right after the t-th ``step()`` and *before* any auto-reset.
Transition t (state s_t, action a_t) is seen by the discriminator as the stack

    (o_{t-2}, o_{t-1}, o_t, o_{t+1}),   shape (4, 64, 64), uint8,

with indices below 0 clamped to 0: the first transitions repeat ``o_0``
(t=0 -> (o_0, o_0, o_0, o_1); t=1 -> (o_0, o_0, o_1, o_2)). A stack never spans two
episodes. :func:`frame_stacks` builds them from a saved episode, :class:`FrameCapture`
builds the same stacks online, so demos and imitator rollouts agree exactly.

A *stack stride* k > 1 (``make_env(stack_stride=k)``, ``frame_stacks(frames, k)``) spaces
the four frames k control steps apart, (o_{t+1-3k}, o_{t+1-2k}, o_{t+1-k}, o_{t+1}), with
the same clamping: the stack then spans 3k steps of motion instead of 3, the same frames
seen over a longer time. k = 1 is the paper's stack.

The ``info`` keys the kit writes
--------------------------------
Per env (one ``info`` dict per env of a VecEnv); k = ``render_substeps``; "step" and
"reset" say which calls write the key. Writers are this module's wrappers unless named.

============  ===========  =======  =======================  ===============================
key           shape        dtype    written by               read by
============  ===========  =======  =======================  ===============================
frame         (64, 64)     uint8    FrameCapture: reset      PixelObservation (reset),
                                    o_0, step o_{t+1}        RenderSubsteps, tests
frame_index   ()           int      FrameCapture: reset 0,   methods.callback (VIDEO_KEYS),
                                    step t+1; RenderSubsteps methods.tcn (time alignment),
                                                             methods.runner (constant reward)
frame_stack   (4, 64, 64)  uint8    FrameCapture,            methods.callback -> methods.runner
                                    RenderSubsteps: step     (D's update and reward),
                                                             methods.tcn, methods.bco,
                                                             PixelObservation (observation)
frames        (k, 64, 64)  uint8    RenderSubsteps: step     demos.record_demos
state         (obs_dim,)   float64  ProprioTransition: step  methods.gail, methods.
                                    (s_t, privileged)        gaifo_state
action        (act_dim,)   float32  ProprioTransition: step  methods.gail
                                    (a_t as executed)
next_state    (obs_dim,)   float64  ProprioTransition: step  methods.gaifo_state
                                    (s_{t+1})
true_reward   ()           float    rewards.HideTrueReward:  nothing in the kit: kept for
                                    VecEnv step              diagnostics (learner sees 0)
episode       {r, l, t}    float    SB3 Monitor: last step   methods.callback (true returns
                                    of an episode            per iteration)
============  ===========  =======  =======================  ===============================

SB3's ``DummyVecEnv`` adds ``terminal_observation`` (obs shape) at an auto-reset; the kit
never reads it, because every key above is taken inside the env, before the reset.

Rendering
---------
``render()`` returns a (64, 64) uint8 *grayscale* frame and the env reports
``render_mode == "rgb_array"`` (the only mode it has), so tools that ask for frames get
them; unlike gymnasium's convention the frame has no colour axis. The camera is the
domain's (``domains.DomainSpec.camera``) unless ``make_env(camera=...)`` overrides it.
Every wrapper records its constructor arguments (``gymnasium.utils.RecordConstructorArgs``),
so ``gymnasium.make(env.spec)`` rebuilds a kit env and ``check_env`` accepts it.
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
    """Frame offsets of transition t's stack relative to t, oldest first: (4,) int.

    ``stride`` = control steps between the stack's frames; the newest frame is always
    o_{t+1}. ``stack_offsets(1)`` is :data:`STACK_OFFSETS`, ``stack_offsets(4)`` is
    (-11, -7, -3, 1).
    """
    if isinstance(stride, bool) or not isinstance(stride, (int, np.integer)) or stride < 1:
        raise ValueError(f"stack_stride must be a positive integer, got {stride!r}")
    return 1 + stride * (STACK_OFFSETS - 1)


#: what the kit can imitate, in words (for error messages)
SUPPORTED = ("gymnasium MuJoCo envs with continuous (Box) actions, e.g. "
             f"{', '.join(PAPER_DOMAINS[1:])}, and MountainCarContinuous-v0")


class GrayscaleVideo(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """``render()`` returns the current state as a (64, 64) uint8 grayscale frame.

    The renderer (and its GL context) is created lazily, at the first ``render()``, so
    that envs used only for training on proprioception never pay for it.

    Args:
        env: a MuJoCo env or MountainCar(Continuous).
        size: frame height and width (pixels).
        camera: the MuJoCo camera, a ``CameraSpec`` or its fields as a dict; ``None`` =
            the domain's (``get_spec(id).camera``).
    """

    def __init__(self, env: gym.Env, size: int = FRAME_SIZE,
                 camera: CameraSpec | dict | None = None):
        if isinstance(camera, dict):  # as env.spec stores it: tuples became lists
            camera = CameraSpec(**_tuple_fields(camera))
        # recorded as plain data, so env.spec stays JSON-serialisable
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
    ``info["frame"]``, its index t+1 in ``info["frame_index"]``, and the transition's
    stack (o_{t-2}, o_{t-1}, o_t, o_{t+1}) in ``info["frame_stack"]`` (with a stride k:
    (o_{t+1-3k}, o_{t+1-2k}, o_{t+1-k}, o_{t+1}), :func:`stack_offsets`). Because the frame
    is taken here, a VecEnv's auto-reset (which happens after this ``step`` returns) can
    never leak a reset frame into the terminal transition.

    Args:
        env: an env whose ``render()`` returns (64, 64) uint8 frames (:class:`GrayscaleVideo`).
        stack_stride: control steps between the stack's frames (:func:`stack_offsets`);
            1 = consecutive frames, the paper's.
    """

    def __init__(self, env: gym.Env, stack_stride: int = 1):
        stack_offsets(stack_stride)  # validates
        gym.utils.RecordConstructorArgs.__init__(self, stack_stride=stack_stride)
        gym.Wrapper.__init__(self, env)
        self.stack_stride = stack_stride
        # the 3k frames before o_{t+1}: o_{t+1-3k} .. o_t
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
        k = self.stack_stride   # o_{t+1-3k}, o_{t+1-2k}, o_{t+1-k}: every k-th frame back
        info["frame_stack"] = np.stack([*list(self._history)[::k], frame])
        self._history.append(frame)
        return obs, reward, terminated, truncated, info


class RenderSubsteps(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """One control step = ``substeps`` steps of an env whose physics step is ``substeps``
    times shorter, each one rendered: frames closer in time than the control step, the
    lever the paper proposes for domains that move fast between frames (HalfCheetah).

    Wraps a :class:`FrameCapture` over an env made with ``frame_skip / substeps`` (see
    ``make_env(render_substeps=...)``). The action is held for the ``substeps`` inner
    steps, so the dynamics are the original env's. The reward is the mean of the inner
    rewards, which equals the original env's reward wherever the reward is a rate (the
    velocity terms and per-step bonuses and costs of gymnasium's MuJoCo envs). The
    control step ends early at an inner termination or truncation. ``info`` is the last
    inner step's, so ``info["frame_stack"]`` holds the latest four *inner* frames, plus
    ``info["frames"]``, (substeps, 64, 64) uint8, this control step's frames. If the
    episode ends within a control step, its last frame is repeated to fill the step
    (and the stack and frame index follow), as in a recorded demo.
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
        if missing:  # pad as a saved demo is padded, so its stacks match these exactly
            frames += [frames[-1]] * missing
            padded = np.concatenate([info["frame_stack"], info["frame_stack"][-1:].repeat(
                missing, axis=0)])
            info["frame_stack"] = padded[-STACK:]
            info["frame_index"] += missing
        info["frames"] = np.stack(frames)
        return obs, float(np.mean(rewards)), terminated, truncated, info


class PixelObservation(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Observation = the latest frame stack (o_{t-2}, o_{t-1}, o_t, o_{t+1}) after a step,
    (o_0, o_0, o_0, o_0) after a reset: (4, 64, 64) uint8, for policies that see only
    video (GAIfO, BCO). Wraps a :class:`FrameCapture` env; the proprioceptive state is
    dropped."""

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
    """Puts the proprioceptive transition into ``info``: ``info["state"]`` s_t and
    ``info["next_state"]`` s_{t+1}, (obs_dim,) float64, and ``info["action"]`` a_t as
    executed (after the learner's clipping), (act_dim,) float32.

    Privileged data: only the oracle baselines (GAIL, state-only GAIfO) read it. Taken
    inside the env, so s_{t+1} of a terminal transition is the true last state, never
    the state a VecEnv's auto-reset puts in its place.
    """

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


def closest_env_ids(env_id: str, n: int = 3) -> list[str]:
    """The registered gymnasium ids nearest to ``env_id`` in spelling (best first)."""
    return difflib.get_close_matches(str(env_id), list(gym.registry), n=n, cutoff=0.5)


def check_env_id(env_id: str) -> str:
    """``env_id`` if gymnasium has it registered, else a ValueError that names the
    closest registered ids (``"Hopper-v9"`` -> did you mean ``Hopper-v5``)."""
    if env_id in gym.registry:
        return env_id
    close = closest_env_ids(env_id)
    hint = f"; did you mean {close[0]!r}?" if close else "; see gymnasium.pprint_registry()"
    raise ValueError(f"{env_id!r} is not a registered gymnasium env id{hint}")


def unsupported_reason(env: gym.Env) -> str | None:
    """Why the kit cannot imitate on ``env`` (no 64x64 renderer, or discrete actions),
    or ``None`` if it can."""
    base = env.unwrapped
    if not (hasattr(base, "model") or hasattr(base, "goal_position")):
        return "is neither a MuJoCo env nor MountainCar, so the kit cannot render it"
    if not isinstance(env.action_space, gym.spaces.Box):
        return f"has discrete actions ({env.action_space})"
    return None


def check_supported_env(env_id: str) -> str:
    """``env_id`` if the kit can render it and imitate on it, else a ValueError that says
    what is supported. Makes (and closes) the env once; no renderer is created."""
    make_env(env_id).close()
    return env_id


def resolve_camera(env_id: str, camera: CameraSpec | dict | None) -> CameraSpec:
    """The camera of ``make_env(env_id, camera=camera)``.

    Args:
        camera: ``None`` = the domain's camera (``get_spec(env_id).camera``); a
            :class:`~ifo_kit.domains.CameraSpec` = that camera; a dict = the domain's
            camera with these fields replaced, e.g. ``{"azimuth": 135, "elevation":
            -20}`` (keys: ``track_body``, ``lookat``, ``distance``, ``elevation``,
            ``azimuth``, ``robot_rgb``; ``lookat`` takes effect with ``track_body=None``,
            a fixed camera).
    """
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
    """``gym.make(env_id, **gym_kwargs)``, with one-line ValueErrors for an unknown id, a
    bad keyword, or an env the kit cannot imitate on."""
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
        env_id: any gymnasium id of a MuJoCo env with continuous actions, or
            MountainCarContinuous-v0.
        seed: seeds the first ``reset`` and the action space; ``None`` leaves them unseeded.
        capture: also record a frame per step into ``info`` (see :class:`FrameCapture`).
        observation: "state" (proprioception) or "pixels" (the (4, 64, 64) frame stack,
            :class:`PixelObservation`; implies ``capture``).
        transitions: also put the proprioceptive (s_t, a_t, s_{t+1}) into ``info``
            (:class:`ProprioTransition`; privileged, for the oracle baselines).
        render_substeps: frames rendered per control step (:class:`RenderSubsteps`;
            implies ``capture``). Must divide the MuJoCo env's ``frame_skip``.
        camera: the viewpoint (:func:`resolve_camera`): ``None`` = the domain's camera;
            a ``CameraSpec``; or a dict of overrides of the domain's camera, e.g.
            ``{"azimuth": 135}`` to film the expert from another side. MuJoCo envs only
            (MountainCar is drawn in 2-D).
        stack_stride: control steps between the frames of ``info["frame_stack"]``
            (:func:`stack_offsets`; implies ``capture`` when not 1). 1 = the paper's
            consecutive frames. Not with ``render_substeps``.
        **gym_kwargs: passed to ``gym.make`` (e.g. ``terminate_when_unhealthy=False``).

    Returns:
        env with ``observation_space`` = the proprioceptive state (float) or the frame
        stack, and ``render() -> np.ndarray`` of shape (64, 64), dtype uint8.

    Raises:
        ValueError: an id gymnasium does not have (with the closest registered id), an
            env the kit cannot render or with discrete actions, a bad keyword, option
            or camera field.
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
    """``gym.make`` kwargs of the inner env of :class:`RenderSubsteps`: a physics step
    ``substeps`` times shorter, a time limit ``substeps`` times longer."""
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
    """Stacks of four frames for every transition of one episode.

    Args:
        frames: (T + 1, H, W) uint8, the frames o_0 .. o_T of one episode.
        stride: control steps between a stack's frames (:func:`stack_offsets`).

    Returns:
        (T, 4, H, W) uint8; row t is (o_{t-2}, o_{t-1}, o_t, o_{t+1}), indices clamped at 0
        (with ``stride`` k: (o_{t+1-3k}, o_{t+1-2k}, o_{t+1-k}, o_{t+1})).
    """
    offsets = stack_offsets(stride)
    frames = np.asarray(frames)
    if frames.ndim != 3 or len(frames) < 2:
        raise ValueError(f"frames must be (T+1, H, W) with T >= 1, got shape {frames.shape}")
    transitions = len(frames) - 1
    index = np.clip(np.arange(transitions)[:, None] + offsets[None, :], 0, None)
    return frames[index]
