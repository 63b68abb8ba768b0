"""PPO experts: train with the RL-Zoo hyperparameters, ship, load.

An expert is an SB3 PPO policy plus its frozen VecNormalize observation statistics;
``expert.predict(raw_obs)`` works on plain env observations. A shipped expert
(``ifo_kit/pretrained/<env_id>/``) is ``policy.zip`` (``PPO.load`` reads it),
``obs_norm.npz`` (mean, var, clip, epsilon) and ``meta.json`` (provenance).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ifo_kit.domains import get_spec
from ifo_kit.runs import atomic_write, atomic_write_json, torch_threads

PRETRAINED_DIR = Path(__file__).parent / "pretrained"


def pretrained_path(env_id: str) -> Path:
    return PRETRAINED_DIR / env_id


def ppo_kwargs(table: dict) -> dict:
    """The domain table's PPO settings as SB3 arguments (``"lin_X"``: linear from X to 0)."""
    kwargs = dict(table)
    rate = kwargs.get("learning_rate")
    if isinstance(rate, str):
        if not rate.startswith("lin_"):
            raise ValueError(f"learning rate {rate!r}: use a number or 'lin_<number>'")
        start = float(rate[4:])
        kwargs["learning_rate"] = lambda progress_remaining: progress_remaining * start
    return kwargs


def policy_kwargs_for(spec) -> dict:
    """``DomainSpec.policy_kwargs`` as SB3's: ``"activation"`` ("relu"/"tanh") becomes
    ``activation_fn``, a ``net_arch`` dict gets fresh lists."""
    import torch.nn as nn

    kwargs = dict(spec.policy_kwargs)
    if "activation" in kwargs:
        kwargs["activation_fn"] = {"relu": nn.ReLU, "tanh": nn.Tanh}[kwargs.pop("activation")]
    if "net_arch" in kwargs and isinstance(kwargs["net_arch"], dict):
        kwargs["net_arch"] = {k: list(v) for k, v in kwargs["net_arch"].items()}
    return kwargs


@dataclass
class Expert:
    """A frozen policy that takes *raw* env observations.

    Attributes:
        policy: the SB3 policy (no optimiser, no algorithm).
        obs_mean, obs_var: VecNormalize statistics (obs_dim,); None for pixel policies.
        clip_obs, epsilon: VecNormalize's clip and epsilon.
        meta: provenance (command, seed, steps, measured return).
        zip_data: SB3's saved attributes (spaces, policy class and kwargs), for saving.
        observation: "state" or "pixels" (``make_env``'s argument).
    """

    policy: object
    obs_mean: np.ndarray
    obs_var: np.ndarray
    clip_obs: float = 10.0
    epsilon: float = 1e-8
    meta: dict | None = None
    zip_data: dict | None = None
    observation: str = "state"

    @classmethod
    def from_algorithm(cls, model, obs_rms, clip_obs: float, epsilon: float,
                       meta: dict | None = None, observation: str = "state") -> Expert:
        """Freeze a trained SB3 algorithm and its VecNormalize statistics."""
        import io

        from stable_baselines3.common.save_util import load_from_zip_file

        buffer = io.BytesIO()
        model.save(buffer, exclude=["rollout_buffer", "ep_info_buffer", "ep_success_buffer",
                                    "env", "logger", "_logger"])
        buffer.seek(0)
        data, _, _ = load_from_zip_file(buffer, device="cpu", load_data=True)
        mean = None if obs_rms is None else obs_rms.mean.copy()
        var = None if obs_rms is None else obs_rms.var.copy()
        return cls(model.policy, mean, var, float(clip_obs), float(epsilon), meta, data,
                   observation)

    @property
    def fingerprint(self) -> str:
        """12 hex digits of a SHA-256 over the policy's parameters and normalisation
        statistics (recorded in demo files and result rows)."""
        import hashlib

        digest = hashlib.sha256()
        for name, tensor in sorted(self.policy.state_dict().items()):
            digest.update(name.encode())
            digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
        for stats in (self.obs_mean, self.obs_var):
            if stats is not None:
                digest.update(np.ascontiguousarray(stats, dtype=np.float64).tobytes())
        return digest.hexdigest()[:12]

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """clip((obs - mean) / sqrt(var + eps), +-clip) as float32; identity for pixels."""
        if self.obs_mean is None:
            return obs
        normed = (np.asarray(obs, dtype=np.float64) - self.obs_mean) / np.sqrt(
            self.obs_var + self.epsilon)
        return np.clip(normed, -self.clip_obs, self.clip_obs).astype(np.float32)

    def predict(self, obs: np.ndarray, state=None, episode_start: np.ndarray | None = None,
                deterministic: bool = True):
        """SB3's ``predict`` over *raw* observations: obs (obs_dim,) or (n_envs, obs_dim)
        (pixels: (4, 64, 64) or a batch) -> (action clipped to the action space, None)."""
        return self.policy.predict(self.normalize(obs), state=state,
                                   episode_start=episode_start, deterministic=deterministic)

    def save(self, directory: str | os.PathLike) -> Path:
        """Write policy.zip (SB3's format, loadable by ``PPO.load``/``SAC.load``, with
        hyperparameter-only optimiser states), obs_norm.npz and meta.json. Creates no
        network and draws no random number."""
        from stable_baselines3.common.save_util import save_to_zip_file

        if self.zip_data is None:
            raise ValueError("this Expert has no SB3 attributes to save; build it with "
                             "Expert.from_algorithm or load_expert")
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        params = {"policy": self.policy.state_dict(),
                  **sb3_optimizer_states(self.policy, self.zip_data)}
        normalised = self.obs_mean is not None
        norm = dict(mean=self.obs_mean if normalised else np.zeros(0),
                    var=self.obs_var if normalised else np.zeros(0), normalised=normalised,
                    clip_obs=self.clip_obs, epsilon=self.epsilon,
                    observation=np.array(self.observation))

        def write_policy(tmp: Path) -> None:
            with open(tmp, "wb") as handle:  # a file object: no suffix is added
                save_to_zip_file(handle, data=self.zip_data, params=params)

        def write_norm(tmp: Path) -> None:
            with open(tmp, "wb") as handle:
                np.savez(handle, **norm)

        atomic_write(directory / "policy.zip", write_policy)
        atomic_write(directory / "obs_norm.npz", write_norm)
        if self.meta is not None:
            atomic_write_json(directory / "meta.json", self.meta)
        return directory


def sb3_optimizer_states(policy, zip_data: dict) -> dict:
    """The optimiser state dicts SB3's ``load`` requires beside ``"policy"``, with their
    hyperparameters and an empty ``state`` (no Adam moments).

    Returns:
        PPO: ``{"policy.optimizer"}``; SAC: ``{"actor.optimizer", "critic.optimizer"}``
        and, when ``zip_data["ent_coef"]`` is ``"auto..."``, ``"ent_coef_optimizer"``.
    """
    import torch
    from stable_baselines3.sac.policies import SACPolicy

    def fresh(optimizer) -> dict:
        return {"state": {}, "param_groups": optimizer.state_dict()["param_groups"]}

    if not isinstance(policy, SACPolicy):
        return {"policy.optimizer": fresh(policy.optimizer)}
    states = {"actor.optimizer": fresh(policy.actor.optimizer),
              "critic.optimizer": fresh(policy.critic.optimizer)}
    ent_coef = (zip_data or {}).get("ent_coef")
    if isinstance(ent_coef, str) and ent_coef.startswith("auto"):
        rate = policy.actor.optimizer.param_groups[0]["lr"]
        states["ent_coef_optimizer"] = fresh(
            torch.optim.Adam([torch.zeros(1, requires_grad=True)], lr=rate))
    return states


def _load_policy(zip_path: Path):
    """Rebuild the SB3 policy from a zip."""
    from stable_baselines3.common.save_util import load_from_zip_file

    data, params, _ = load_from_zip_file(zip_path, device="cpu")
    kwargs = dict(data.get("policy_kwargs") or {})
    if "use_sde" in data:
        kwargs["use_sde"] = data["use_sde"]
    policy = data["policy_class"](data["observation_space"], data["action_space"],
                                  lambda _: 0.0, **kwargs)
    policy.load_state_dict(params["policy"])
    policy.set_training_mode(False)
    return policy, data


def load_expert(env_id_or_dir: str | os.PathLike) -> Expert:
    """Load a shipped expert by env id, or an expert directory written by :meth:`Expert.save`."""
    path = Path(env_id_or_dir)
    if not (path / "policy.zip").exists():
        path = pretrained_path(str(env_id_or_dir))
    if not (path / "policy.zip").exists():
        raise FileNotFoundError(_no_expert_message(str(env_id_or_dir)))
    policy, data = _load_policy(path / "policy.zip")
    norm = np.load(path / "obs_norm.npz")
    meta_path = path / "meta.json"
    meta = json.loads(meta_path.read_text()) if meta_path.exists() else None
    normalised = bool(norm["normalised"]) if "normalised" in norm.files else True
    observation = str(norm["observation"]) if "observation" in norm.files else "state"
    return Expert(policy, norm["mean"] if normalised else None,
                  norm["var"] if normalised else None, float(norm["clip_obs"]),
                  float(norm["epsilon"]), meta, data, observation)


def _no_expert_message(name: str) -> str:
    """Why there is no expert for ``name`` and what to do."""
    from ifo_kit.envs import check_supported_env

    shipped = sorted(p.parent.name for p in PRETRAINED_DIR.glob("*/policy.zip"))
    problem = f"no expert at {name!r} (shipped experts: {', '.join(shipped)})"
    if os.sep in name or Path(name).is_dir():
        return f"{problem}; an expert folder holds policy.zip, obs_norm.npz and meta.json"
    try:
        check_supported_env(name)
    except ValueError as exc:
        return f"{problem}: {exc}"
    return (f"{problem}. Train one with `python -m ifo_kit expert --env {name} --out DIR` "
            f"or ifo_kit.train_expert({name!r})")


def train_expert(env_id: str, steps: int | None = None, seed: int | None = None,
                 out_dir: str | os.PathLike | None = None, profile: str = "full",
                 checkpoint_every: int = 50_000, progress_bar: bool = True,
                 eval_episodes: int = 50, verbose: int = 0, threads: int = 1) -> Expert:
    """Train a PPO expert on the true reward with the domain table's hyperparameters.

    Observations and rewards are normalised with VecNormalize; the statistics are frozen
    into the returned :class:`Expert`. Checkpoints go to ``out_dir/checkpoints`` every
    ``checkpoint_every`` steps; rerunning with the same ``out_dir`` resumes.

    Args:
        steps: total env steps; ``None`` = the domain table's budget for ``profile``.
        seed: ``None`` = the domain's ``expert_seed`` (reproduces the shipped expert).
        out_dir: checkpoints, ``progress.csv`` and the final expert; ``None`` = memory only.
        eval_episodes: deterministic episodes for the return stored in ``meta``.
        threads: torch CPU threads while training (a seed repeats only at the same count).

    Returns:
        the trained :class:`Expert`, with ``meta["return_mean"]``, ``["return_std"]``.
    """
    from ifo_kit.envs import check_supported_env

    check_supported_env(env_id)  # before any folder is made
    spec = get_spec(env_id)
    steps = int(steps if steps is not None else spec.steps("expert", profile))
    seed = spec.expert_seed if seed is None else int(seed)
    if steps <= 0:
        raise ValueError(f"steps must be positive, got {steps}")
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    with torch_threads(threads):
        return _train_expert(env_id, spec, steps, seed, out_dir, checkpoint_every,
                             progress_bar, eval_episodes, verbose, threads)


def _train_expert(env_id, spec, steps, seed, out_dir, checkpoint_every, progress_bar,
                  eval_episodes, verbose, threads) -> Expert:
    """:func:`train_expert` after its arguments are checked."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CheckpointCallback
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from ifo_kit.envs import make_env
    from ifo_kit.evaluation import evaluate
    from ifo_kit.logs import resumable_csv_logger

    torch.manual_seed(seed)
    start = time.time()

    venv = DummyVecEnv([lambda: Monitor(make_env(env_id))])
    venv.seed(seed)
    ppo_settings = ppo_kwargs(spec.ppo)
    checkpoint_dir = Path(out_dir) / "checkpoints" if out_dir else None
    latest = _latest_checkpoint(checkpoint_dir) if checkpoint_dir else None
    if latest is not None:
        model_path, norm_path = latest
        venv = VecNormalize.load(str(norm_path), venv)
        model = PPO.load(model_path, env=venv, device="cpu")
        print(f"resuming {env_id} from {model_path.name} at {model.num_timesteps} steps")
    else:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=ppo_settings["gamma"])
        model = PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=verbose,
                    policy_kwargs=policy_kwargs_for(spec), **ppo_settings)
    callbacks = []
    if out_dir:
        callbacks.append(CheckpointCallback(
            max(checkpoint_every, 1), str(checkpoint_dir), name_prefix="ppo",
            save_vecnormalize=True))
    remaining = steps - model.num_timesteps
    if remaining > 0:
        with (resumable_csv_logger(model, Path(out_dir) / "logs") if out_dir
              else contextlib.nullcontext()):
            model.learn(remaining, callback=callbacks, progress_bar=progress_bar,
                        reset_num_timesteps=latest is None)
    venv.training = False
    venv.norm_reward = False
    meta = {"env_id": env_id, "seed": seed, "steps": int(model.num_timesteps),
            "hyperparameters": spec.ppo, "policy_kwargs": spec.policy_kwargs,
            "torch_threads": int(threads), "train_seconds": round(time.time() - start, 1)}
    expert = Expert.from_algorithm(model, venv.obs_rms, venv.clip_obs, venv.epsilon, meta)
    if eval_episodes:
        result = evaluate(expert, env_id, n_episodes=eval_episodes, seed=10_000 + seed)
        meta.update(return_mean=result.mean, return_std=result.std,
                    return_stderr=result.stderr, eval_episodes=result.n_episodes,
                    eval_seed=10_000 + seed)
    if out_dir:
        expert.save(Path(out_dir) / "expert")
    venv.close()
    return expert


def _latest_checkpoint(directory: Path | None):
    if directory is None or not directory.exists():
        return None
    models = sorted(directory.glob("ppo_*_steps.zip"),
                    key=lambda p: int(p.stem.split("_")[1]))
    for model_path in reversed(models):
        step = model_path.stem.split("_")[1]
        norm_path = directory / f"ppo_vecnormalize_{step}_steps.pkl"
        if norm_path.exists():
            return model_path, norm_path
    return None


def install_expert(expert_dir: str | os.PathLike, env_id: str) -> Path:
    """Copy a trained expert directory into the package's ``pretrained/`` folder."""
    target = pretrained_path(env_id)
    tmp = target.with_name(target.name + ".tmp")
    if tmp.exists():
        shutil.rmtree(tmp)
    shutil.copytree(expert_dir, tmp)
    if target.exists():
        shutil.rmtree(target)
    os.replace(tmp, target)
    return target
