"""How well could BCO's inverse model label the expert if it saw the state, not frames?

BCO's labels can be poor for two separate reasons: the frames may not show the action
(``ifo_kit.research.visibility``), or the exploration data may never visit states like the
expert's, so that an inverse model, however good its input, is asked about states it never
saw. This module measures the second reason alone: it trains an MLP inverse model on the
*proprioceptive* transitions of BCO's own exploration (the same policies,
``bco.exploration_policy``) and labels the expert's transitions with it::

    M_state(s_t, s_{t+1} - s_t) ~ a_t      fitted by MSE on the exploration data
    bound = corr(M_state(s^e_t, s^e_{t+1} - s^e_t), a^e_t)   per action dimension

A pixel model is unlikely to beat this bound, since it sees less than the state. The
*far* share says why a bound is low: the share of expert states with a coordinate more
than 3 exploration standard deviations from the exploration mean. States that random
actions never visit (a hopping gait is never reached by chance) can only come from the
clone itself, which is what BCO(alpha)'s rounds add; being far from the exploration is
not always fatal where the dynamics carry over. What the bound measured on each shipped
domain, with the command, is in the report's implementation notes
(``docs/implementation_notes.md``, inverse_bound).

Privileged: reads proprioceptive states and the expert's actions; a diagnostic for the
lesson, never an input of a method.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn as nn


@dataclass(frozen=True)
class InverseBound:
    """Labels of the expert's transitions by a state-based inverse model.

    Attributes:
        correlation: (act_dim,) Pearson correlation of labels with the expert's actions.
        validation_mse: the model's MSE on held-out exploration transitions (last 10%).
        action_variance: variance of the exploration actions (the MSE of predicting their mean).
        far_share: share of expert states with a coordinate more than 3 standard
            deviations (of the exploration states) from the exploration mean.
        exploration_steps, expert_transitions: the data sizes.
    """

    correlation: np.ndarray
    validation_mse: float
    action_variance: float
    far_share: float
    exploration_steps: int
    expert_transitions: int


def _transitions(env_id: str, policy, steps: int, seed: int):
    """``steps`` transitions (s_t, a_t, s_{t+1}) of ``policy`` (``predict(obs) -> (action,
    _)``), as float32 arrays; episodes are reset with seeds ``seed, seed + 1, ...`` and
    ``policy.new_episode()`` is called at each reset (as ``bco.collect`` does, without
    rendering)."""
    from ifo_kit.envs import make_env

    env = make_env(env_id)
    states, actions, next_states = [], [], []
    obs, _ = env.reset(seed=seed)
    episode = 0
    try:
        while len(states) < steps:
            action = np.asarray(policy.predict(obs)[0], np.float32)
            next_obs, _, terminated, truncated, _ = env.step(action)
            states.append(obs)
            actions.append(action.reshape(-1))
            next_states.append(next_obs)
            obs = next_obs
            if terminated or truncated:  # s_{t+1} above is the true last state, not a reset's
                episode += 1
                obs, _ = env.reset(seed=seed + episode)
                if hasattr(policy, "new_episode"):
                    policy.new_episode()
    finally:
        env.close()
    return (np.asarray(states, np.float32), np.asarray(actions, np.float32),
            np.asarray(next_states, np.float32))


def state_inverse_bound(expert, env_id: str, exploration: str = "multiscale",
                        steps: int = 20_000, n_expert_episodes: int = 3, seed: int = 0,
                        expert_seed: int = 123, epochs: int = 60,
                        learning_rate: float = 1e-3) -> InverseBound:
    """Fit an MLP inverse model on BCO's exploration in state space; label the expert.

    Args:
        expert: the expert (``predict(obs, deterministic=True)``), run for the labels'
            ground truth (its actions are read here, for the diagnostic only).
        env_id: the domain.
        exploration: ``BCOOptions.exploration`` ("multiscale", BCO's default, or "uniform").
        steps: exploration transitions.
        n_expert_episodes: expert episodes labelled (``record_demos``, reset seeds
            ``expert_seed, expert_seed + 1, ...``).
        seed: seeds the exploration and the model.
        epochs: passes of Adam (minibatches of 256) over the exploration data.

    Returns:
        :class:`InverseBound`.
    """
    from ifo_kit.demos import record_demos
    from ifo_kit.envs import make_env
    from ifo_kit.methods.bco import BCOOptions, exploration_policy

    env = make_env(env_id)
    low, high = env.action_space.low, env.action_space.high
    env.close()
    policy = exploration_policy(BCOOptions(exploration=exploration), low, high, seed)
    states, actions, next_states = _transitions(env_id, policy, steps, seed)
    # the expert's episodes as the kit records demos (the privileged part: states, actions)
    demos = record_demos(expert, env_id, n_expert_episodes, seed=expert_seed, progress=False)
    e_states = np.concatenate([s[:-1] for s in demos.privileged.states]).astype(np.float32)
    e_next = np.concatenate([s[1:] for s in demos.privileged.states]).astype(np.float32)
    e_actions = np.concatenate(demos.privileged.actions)

    def features(s, s_next):  # (N, 2 * obs_dim): the state and its change
        return np.concatenate([s, s_next - s], axis=1)

    inputs, expert_inputs = features(states, next_states), features(e_states, e_next)
    mean, std = inputs.mean(0), inputs.std(0) + 1e-6
    x = torch.as_tensor((inputs - mean) / std)
    x_expert = torch.as_tensor((expert_inputs - mean) / std)
    y = torch.as_tensor(actions)
    torch.manual_seed(seed)
    model = nn.Sequential(nn.Linear(x.shape[1], 256), nn.ReLU(), nn.Linear(256, 256),
                          nn.ReLU(), nn.Linear(256, y.shape[1]))
    optimizer = torch.optim.Adam(model.parameters(), lr=learning_rate)
    n_train = int(0.9 * len(x))
    rng = np.random.default_rng(seed)
    for _ in range(epochs):
        for batch in np.array_split(rng.permutation(n_train), max(1, n_train // 256)):
            loss = (model(x[batch]) - y[batch]).pow(2).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
    with torch.no_grad():
        validation_mse = (model(x[n_train:]) - y[n_train:]).pow(2).mean().item()
        labels = model(x_expert).numpy()
    correlation = np.array([np.corrcoef(labels[:, k], e_actions[:, k])[0, 1]
                            for k in range(e_actions.shape[1])])
    z = (e_states - states.mean(0)) / (states.std(0) + 1e-6)
    return InverseBound(correlation=correlation, validation_mse=float(validation_mse),
                        action_variance=float(actions.var()),
                        far_share=float((np.abs(z) > 3).any(axis=1).mean()),
                        exploration_steps=len(states), expert_transitions=len(e_states))
