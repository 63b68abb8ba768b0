"""BCO baseline: Behavioural Cloning from Observation (Torabi, Warnell, Stone 2018).

1. **Explore.** Run a random policy in the imitator's own env and record, for every
   transition t, its frame stack x_t = (o_{t-2}, o_{t-1}, o_t, o_{t+1}) and action a_t.
2. **Inverse dynamics.** Fit M(x_t) ~ a_t, a CNN, by mean squared error.
3. **Label the demos.** Infer the expert's actions from its video: a_hat_t = M(x_t).
4. **Clone.** Fit a CNN policy pi(o_{t-3}..o_t) ~ a_hat_t by mean squared error; the policy
   sees only video (``make_env(observation="pixels")``).
5. **BCO(alpha)** (``method_options={"alpha": a, "iterations": k}``): k more rounds, each
   running the current policy for ``alpha x`` the exploration steps, adding those
   transitions to M's data, retraining M, relabelling, recloning.

The total env interaction (exploration plus post-demonstration rounds) is ``config.steps``.
Known weakness (the paper's explanation of BCO's low scores): compounding errors of
behavioural cloning, since the policy is never trained on states it drifts into.

``method_options``: ``alpha`` (0.0), ``iterations`` (3 when alpha > 0), ``epochs`` (10),
``batch_size`` (128), ``learning_rate`` (3e-4).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn


def _encoder() -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(4, 16, 8, stride=4), nn.ReLU(),
                         nn.Conv2d(16, 32, 4, stride=2), nn.ReLU(),
                         nn.Conv2d(32, 32, 3), nn.ReLU(), nn.Flatten(),
                         nn.Linear(32 * 4 * 4, 256), nn.ReLU())


class StackRegressor(nn.Module):
    """CNN: (B, 4, 64, 64) uint8 -> (B, act_dim) actions in [low, high] (tanh-scaled).
    Used both as the inverse dynamics model and as the cloned policy."""

    def __init__(self, low: np.ndarray, high: np.ndarray):
        super().__init__()
        self.body = _encoder()
        self.head = nn.Linear(256, len(low))
        self.register_buffer("centre", torch.as_tensor((high + low) / 2, dtype=torch.float32))
        self.register_buffer("half_range", torch.as_tensor((high - low) / 2, dtype=torch.float32))

    def forward(self, stacks) -> torch.Tensor:
        if isinstance(stacks, np.ndarray):
            stacks = torch.from_numpy(stacks)
        return self.centre + self.half_range * torch.tanh(self.head(self.body(stacks.float() / 255.0)))


def fit(model: nn.Module, inputs: np.ndarray, targets: np.ndarray, epochs: int,
        batch_size: int, learning_rate: float, rng: np.random.Generator) -> list[float]:
    """Minibatch MSE regression; returns the mean loss of each epoch."""
    optimizer = torch.optim.Adam(model.parameters(), lr=learning_rate)
    targets = torch.as_tensor(targets, dtype=torch.float32)
    losses = []
    model.train()
    for _ in range(epochs):
        order, total = rng.permutation(len(inputs)), 0.0
        for start in range(0, len(order), batch_size):
            batch = order[start:start + batch_size]
            loss = (model(inputs[batch]) - targets[batch]).pow(2).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += loss.item() * len(batch)
        losses.append(total / len(order))
    model.eval()
    return losses


def policy_inputs(frames: np.ndarray) -> np.ndarray:
    """What the policy saw before action t: (o_{t-3}, .., o_t), clamped at 0; (T, 4, H, W)
    for an episode's T+1 frames (the same stacks ``PixelObservation`` returns)."""
    t = np.arange(len(frames) - 1)
    return frames[np.clip(t[:, None] + np.array([-3, -2, -1, 0]), 0, None)]


def label_demos(inverse_dynamics: StackRegressor, videos) -> tuple[np.ndarray, np.ndarray]:
    """Demo policy inputs (N, 4, 64, 64) and their inferred actions (N, act_dim)."""
    from ifo_kit.envs import frame_stacks

    with torch.no_grad():
        actions = [inverse_dynamics(frame_stacks(v)).numpy() for v in videos]
    return np.concatenate([policy_inputs(v) for v in videos]), np.concatenate(actions)


class PixelPolicy:
    """``predict(obs)`` over (4, 64, 64) frame stacks, for :func:`ifo_kit.evaluate`."""

    observation = "pixels"

    def __init__(self, model: StackRegressor):
        self.model = model

    @torch.no_grad()
    def predict(self, obs, deterministic: bool = True):
        batch = np.asarray(obs)[None] if np.ndim(obs) == 3 else np.asarray(obs)
        action = self.model(batch).numpy()
        return (action[0] if np.ndim(obs) == 3 else action), None


def collect(env_id: str, policy, steps: int, seed: int):
    """Run ``policy`` (None = uniform random) for ``steps`` steps; returns the frame
    stacks x_t (steps, 4, 64, 64) and actions a_t (steps, act_dim)."""
    from ifo_kit.envs import make_env

    env = make_env(env_id, observation="pixels")
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    stacks, actions, episode = [], [], 0
    for _ in range(steps):
        action = env.action_space.sample() if policy is None else policy.predict(obs)[0]
        obs, _, terminated, truncated, info = env.step(action)
        stacks.append(info["frame_stack"])
        actions.append(np.asarray(action, dtype=np.float32).reshape(-1))
        if terminated or truncated:
            episode += 1
            obs, _ = env.reset(seed=seed + episode)
    env.close()
    return np.stack(stacks), np.stack(actions)


def run(config, video, out_dir: Path, profile: str = "quick", progress_bar: bool = True,
        random_video=None) -> dict:
    from ifo_kit.envs import make_env
    from ifo_kit.evaluation import evaluate
    from ifo_kit.imitation import _atomic_json, result_record, safe_score

    if config.control is not None:
        raise ValueError("BCO has no learned reward, so the survival-bias controls do not "
                         "apply to it")
    options = {"alpha": 0.0, "iterations": 0, "epochs": 10, "batch_size": 128,
               "learning_rate": 3e-4, **config.method_options}
    if options["alpha"] > 0 and not options["iterations"]:
        options["iterations"] = 3
    out_dir.mkdir(parents=True, exist_ok=True)
    start = time.time()
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    space = make_env(config.env_id).action_space
    low, high = space.low.astype(np.float32), space.high.astype(np.float32)
    explore = int(config.steps / (1 + options["alpha"] * options["iterations"]))
    stacks, actions = collect(config.env_id, None, explore, config.seed)
    inverse_dynamics, policy_model = StackRegressor(low, high), StackRegressor(low, high)
    fit_args = (options["epochs"], options["batch_size"], options["learning_rate"], rng)
    curve, env_steps = [], explore
    for iteration in range(options["iterations"] + 1):
        if iteration:  # BCO(alpha): post-demonstration interaction with the current policy
            more = int(options["alpha"] * explore)
            new_stacks, new_actions = collect(config.env_id, PixelPolicy(policy_model), more,
                                              config.seed + 7919 * iteration)
            stacks = np.concatenate([stacks, new_stacks])
            actions = np.concatenate([actions, new_actions])
            env_steps += more
        idm_loss = fit(inverse_dynamics, stacks, actions, *fit_args)
        demo_inputs, demo_actions = label_demos(inverse_dynamics, video.videos)
        bc_loss = fit(policy_model, demo_inputs, demo_actions, *fit_args)
        result = evaluate(PixelPolicy(policy_model), config.env_id, config.curve_episodes,
                          seed=500_000 + iteration)
        curve.append({"iteration": iteration + 1, "env_steps": env_steps,
                      "true_return": result.mean,
                      "normalized_return": safe_score(config.env_id, result.mean),
                      "inverse_dynamics_loss": idm_loss[-1], "bc_loss": bc_loss[-1],
                      "loop_seconds": round(time.time() - start, 2)})
    torch.save({"policy": policy_model.state_dict(),
                "inverse_dynamics": inverse_dynamics.state_dict(), "low": low, "high": high},
               out_dir / "policy.pt")
    evaluation = evaluate(PixelPolicy(policy_model), config.env_id, config.eval_episodes,
                          seed=900_000)
    record = result_record(config, video.n_episodes, profile, evaluation, env_steps,
                           options["iterations"] + 1, time.time() - start, curve)
    _atomic_json(record, out_dir / "result.json")
    return record


def load_bco_policy(run_dir) -> PixelPolicy:
    """The cloned policy of a finished BCO run folder."""
    state = torch.load(Path(run_dir) / "policy.pt", weights_only=False)
    model = StackRegressor(state["low"], state["high"])
    model.load_state_dict(state["policy"])
    model.eval()
    return PixelPolicy(model)
