"""Snapshot and restore of everything an env carries from one step to the next.

A resumed run continues the episodes it was in: the simulator's state, the time limit's
step count, Monitor's running return, :class:`ifo_kit.envs.FrameCapture`'s frames and
every RNG the env draws from. :func:`vec_env_state` collects them as plain data from each
env of a ``DummyVecEnv``; :func:`set_vec_env_state` puts them back into a venv built the
same way, whose next ``step`` then returns bit for bit what the original's would have. An
unknown wrapper is an error (its state would be lost silently).
"""

from __future__ import annotations

from collections import deque

import gymnasium as gym
import numpy as np

#: wrapper class name -> the attributes that carry its state between steps
WRAPPER_STATE = {
    "Monitor": ("rewards", "needs_reset", "episode_returns", "episode_lengths",
                "episode_times", "total_steps"),
    "TimeLimit": ("_elapsed_steps",),
    "OrderEnforcing": ("_has_reset",),
    "PassiveEnvChecker": ("checked_reset", "checked_step", "checked_render"),
    "FrameCapture": ("_history", "_t"),
    "ProprioTransition": ("_state",),
}
#: set on restore (the passive checker's checks ran before the snapshot)
RESTORED_AS = {"PassiveEnvChecker": {"checked_data_reuse": True, "_previous_data": None}}
#: wrappers whose every step depends only on the env inside them
STATELESS_WRAPPERS = {"GrayscaleVideo", "RenderSubsteps", "PixelObservation",
                      "ClipAction", "RescaleAction", "TransformObservation"}


def _layers(env: gym.Env):
    """The wrappers of ``env`` from the outside in, then the base env."""
    while isinstance(env, gym.Wrapper):
        yield env
        env = env.env
    yield env


def _rng_state(rng) -> dict | None:
    return None if rng is None else rng.bit_generator.state


def _set_rng(owner, attribute: str, state) -> None:
    if state is None:
        setattr(owner, attribute, None)
        return
    rng = getattr(owner, attribute, None) or np.random.default_rng()
    rng.bit_generator.state = state
    setattr(owner, attribute, rng)


def _plain(value):
    """Deques of frames as one array; lists and scalars as they are."""
    if isinstance(value, deque):
        return {"deque": np.stack(list(value)) if value else np.zeros((0,)),
                "maxlen": value.maxlen}
    if isinstance(value, np.ndarray):
        return value.copy()
    return value


def from_plain(value):
    """A checkpoint's value back as the env or learner holds it: a saved deque as a
    deque, a tensor (or array) as a fresh numpy array; anything else as it is."""
    if isinstance(value, dict) and "deque" in value:
        frames = np.asarray(value["deque"])
        return deque(list(frames) if frames.ndim > 1 else [], maxlen=value["maxlen"])
    if hasattr(value, "numpy"):          # a tensor, as a checkpoint gives arrays back
        return value.numpy().copy()
    return value.copy() if isinstance(value, np.ndarray) else value


def _base_state(env) -> dict:
    """The simulator's state: MuJoCo's integration state, or a classic-control ``state``."""
    state = {"np_random": _rng_state(getattr(env, "_np_random", None))}
    if hasattr(env, "model") and hasattr(env, "data"):
        import mujoco

        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        physics = np.empty(mujoco.mj_stateSize(env.model, spec), dtype=np.float64)
        mujoco.mj_getState(env.model, env.data, physics, spec)
        state["mujoco"] = physics
    elif hasattr(env, "state"):
        # dtype kept: MountainCar's float32 as float64 would change the later steps
        state["state"] = None if env.state is None else np.array(env.state)
    else:
        raise TypeError(f"cannot snapshot {type(env).__name__}: neither a MuJoCo env nor an "
                        "env with a `state` array")
    return state


def _set_base_state(env, state: dict) -> None:
    _set_rng(env, "_np_random", state["np_random"])
    if "mujoco" in state:
        import mujoco

        physics = np.ascontiguousarray(from_plain(state["mujoco"]), dtype=np.float64)
        mujoco.mj_setState(env.model, env.data, physics, mujoco.mjtState.mjSTATE_INTEGRATION)
    else:
        env.state = None if state["state"] is None else from_plain(state["state"])


def env_state(env: gym.Env) -> dict:
    """Plain data of everything ``env`` (a wrapper chain) carries between steps.

    Raises:
        TypeError: a wrapper in the chain is neither in :data:`WRAPPER_STATE` nor in
            :data:`STATELESS_WRAPPERS`.
    """
    layers = []
    for layer in _layers(env):
        name = type(layer).__name__
        if not isinstance(layer, gym.Wrapper):
            layers.append({"class": name, "base": _base_state(layer)})
        elif name in WRAPPER_STATE:
            layers.append({"class": name, "fields": {
                key: _plain(getattr(layer, key)) for key in WRAPPER_STATE[name]
                if hasattr(layer, key)}})
        elif name in STATELESS_WRAPPERS:
            layers.append({"class": name})
        else:
            raise TypeError(f"cannot snapshot wrapper {name}: list its state in "
                            "ifo_kit.env_state.WRAPPER_STATE (or STATELESS_WRAPPERS)")
    spaces = {key: _rng_state(getattr(env, key)._np_random)
              for key in ("action_space", "observation_space")}
    return {"layers": layers, "spaces": spaces}


def set_env_state(env: gym.Env, state: dict) -> None:
    """Put :func:`env_state`'s snapshot back into ``env``, built the same way.

    Raises:
        ValueError: ``env``'s wrapper chain differs from the snapshot's.
    """
    layers = list(_layers(env))
    names = [type(layer).__name__ for layer in layers]
    saved = [layer["class"] for layer in state["layers"]]
    if names != saved:
        raise ValueError(f"the env is built as {names}, the snapshot as {saved}")
    for layer, layer_state in zip(layers, state["layers"]):
        if "base" in layer_state:
            _set_base_state(layer, layer_state["base"])
        for key, value in layer_state.get("fields", {}).items():
            setattr(layer, key, from_plain(value))
        for key, value in RESTORED_AS.get(layer_state["class"], {}).items():
            setattr(layer, key, value)
    for key, rng in state["spaces"].items():
        _set_rng(getattr(env, key), "_np_random", rng)


def vec_env_state(venv) -> list[dict]:
    """:func:`env_state` of each env of ``venv`` (a ``DummyVecEnv``, possibly inside
    VecEnv wrappers, whose statistics are saved apart)."""
    return [env_state(env) for env in _dummy(venv).envs]


def set_vec_env_state(venv, states: list[dict]) -> None:
    """Restore :func:`vec_env_state`'s snapshot into ``venv``.

    Raises:
        ValueError: the number of envs differs.
    """
    envs = _dummy(venv).envs
    if len(envs) != len(states):
        raise ValueError(f"the snapshot has {len(states)} envs, the venv {len(envs)}")
    for env, state in zip(envs, states):
        set_env_state(env, state)


def _dummy(venv):
    from stable_baselines3.common.vec_env import DummyVecEnv

    while not isinstance(venv, DummyVecEnv):
        if not hasattr(venv, "venv"):
            raise TypeError(f"expected a DummyVecEnv inside VecEnv wrappers, got "
                            f"{type(venv).__name__}")
        venv = venv.venv
    return venv
