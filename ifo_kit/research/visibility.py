"""Is an action visible in the next 64x64 frame? A check on what video can tell.

Every method here learns from frames only, and BCO's inverse dynamics model
``M(o_{t-2}:o_{t+1}) -> a_t`` assumes the action ``a_t`` shows in ``o_{t+1}``. When it does
not, no model can label it: ``M`` can only return the mean action its exploration data
held for frames like these, a bias the clone then replays.

The check, along a policy's own episodes: from the simulator state ``s_t``, step once with
the policy's action ``a_t`` and once with a reference action ``a_ref`` (zero: "doing
nothing"), render both next frames, compare them::

    invisible share = share of t with frame(s_t, a_t) == frame(s_t, a_ref)  (all 4096 pixels)
    action change   = mean_t mean_pixels |frame(s_t, a_t) - frame(s_t, a_ref)|  (gray, 0-255)
    step change     = mean_t mean_pixels |o_{t+1} - o_t|                         (gray, 0-255)

``action change / step change`` says how much of a frame's change from one step to the
next the action itself makes; the rest is the motion the state already carried.

Where the invisible share is high, the expert's actions cannot be read from one
transition of video, so BCO's labels are the exploration data's bias, not the expert's
actions; where every action shows but makes a small share of a frame's change, it is a
small signal beside the moving floor and body, which an inverse model has to find. What
the check measured on each shipped expert, with the command, is in the report's
implementation notes (``docs/implementation_notes.md``, visibility).

Privileged: the check restores simulator states and runs the policy's actions, so it is a
diagnostic for the lesson, never an input of a method.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ActionVisibility:
    """What a policy's actions change in the next frame, over its transitions.

    Attributes:
        env_id: the domain.
        transitions: transitions measured.
        mean_abs_action: mean |a_t| over transitions and action dimensions (env units).
        invisible_share: share of transitions whose next frame under ``a_t`` equals, in
            every uint8 pixel, the next frame under the reference action.
        changed_pixels_median: median over transitions of the pixels (of 64x64) that differ.
        action_gray_change: mean |frame(s_t, a_t) - frame(s_t, a_ref)|, gray levels (0-255).
        step_gray_change: mean |o_{t+1} - o_t| along the episodes, gray levels (0-255).
    """

    env_id: str
    transitions: int
    mean_abs_action: float
    invisible_share: float
    changed_pixels_median: float
    action_gray_change: float
    step_gray_change: float

    @property
    def relative_change(self) -> float:
        """action_gray_change / step_gray_change: the action's share of a step's change
        (``inf`` if the frames never change)."""
        if self.step_gray_change == 0:
            return float("inf") if self.action_gray_change > 0 else 0.0
        return self.action_gray_change / self.step_gray_change


class _SimulatorState:
    """Save and restore the full simulator state of a MuJoCo env or MountainCar."""

    def __init__(self, base_env):
        self.env = base_env
        self.mujoco = hasattr(base_env, "model") and hasattr(base_env, "data")
        if self.mujoco:
            import mujoco

            self._mj = mujoco
            # the integration state: qpos, qvel, act, warm start, controls, time, ...
            self._spec = mujoco.mjtState.mjSTATE_INTEGRATION
            self._size = mujoco.mj_stateSize(base_env.model, self._spec)
        elif not hasattr(base_env, "state"):
            raise ValueError(f"cannot save the state of {type(base_env).__name__}: the check "
                             "supports MuJoCo envs and MountainCar(Continuous)")

    def save(self):
        if self.mujoco:
            state = np.empty(self._size)
            self._mj.mj_getState(self.env.model, self.env.data, state, self._spec)
            return state
        return np.array(self.env.state, copy=True)

    def restore(self, state) -> None:
        if self.mujoco:
            self._mj.mj_setState(self.env.model, self.env.data, state, self._spec)
            self._mj.mj_forward(self.env.model, self.env.data)
        else:
            self.env.state = np.array(state, copy=True)


def action_visibility(policy, env_id: str, n_episodes: int = 3, seed: int = 0,
                      reference_action: np.ndarray | None = None,
                      max_steps: int | None = None) -> ActionVisibility:
    """Measure how visible ``policy``'s actions are in the next 64x64 frame.

    Args:
        policy: anything with ``predict(obs, deterministic=True) -> (action, _)`` over
            the raw proprioceptive observation (an ``Expert``, ``RandomPolicy``, ...).
        env_id: a MuJoCo domain or MountainCarContinuous-v0 (the domain's camera).
        n_episodes: episodes of ``policy``, reset with seeds ``seed, seed + 1, ...``.
        seed: the first episode's reset seed.
        reference_action: (act_dim,) the action compared against; ``None`` = zeros
            (``evaluation.ZeroActionPolicy``'s "doing nothing").
        max_steps: stop each episode after this many steps (``None``: when it ends).

    Returns:
        :class:`ActionVisibility` over all transitions of the episodes.

    Raises:
        ValueError: ``n_episodes`` < 1, or a reference action of the wrong shape.
    """
    from ifo_kit.envs import make_env
    from ifo_kit.evaluation import ZeroActionPolicy

    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    env = make_env(env_id)
    try:
        base = env.unwrapped
        if reference_action is None:
            reference_action = ZeroActionPolicy(env.action_space).action
        reference_action = np.asarray(reference_action, dtype=env.action_space.dtype)
        if reference_action.shape != env.action_space.shape:
            raise ValueError(f"reference_action must have shape {env.action_space.shape}, "
                             f"got {reference_action.shape}")
        changed, action_change, step_change, actions = [], [], [], []
        for episode in range(n_episodes):
            obs, _ = env.reset(seed=seed + episode)
            simulator = _SimulatorState(base)  # after a reset: MountainCar has no state before
            frame = env.render().astype(np.int16)
            steps = 0
            while max_steps is None or steps < max_steps:
                steps += 1
                action, _ = policy.predict(obs, deterministic=True)
                action = np.asarray(action, dtype=env.action_space.dtype).reshape(
                    env.action_space.shape)
                state = simulator.save()
                base.step(reference_action)  # the unwrapped env: no wrapper counts it
                reference_frame = env.render().astype(np.int16)
                simulator.restore(state)
                obs, _, terminated, truncated, _ = env.step(action)
                next_frame = env.render().astype(np.int16)
                difference = np.abs(next_frame - reference_frame)
                changed.append(int((difference > 0).sum()))
                action_change.append(float(difference.mean()))
                step_change.append(float(np.abs(next_frame - frame).mean()))
                actions.append(float(np.abs(action).mean()))
                frame = next_frame
                if terminated or truncated:
                    break
    finally:
        env.close()
    changed = np.asarray(changed)
    return ActionVisibility(
        env_id=env_id, transitions=len(changed), mean_abs_action=float(np.mean(actions)),
        invisible_share=float(np.mean(changed == 0)),
        changed_pixels_median=float(np.median(changed)),
        action_gray_change=float(np.mean(action_change)),
        step_gray_change=float(np.mean(step_change)))
