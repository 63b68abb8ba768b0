"""PPO experts: train with the RL-Zoo hyperparameters, ship, load.

An expert is a Stable-Baselines3 PPO policy plus the VecNormalize observation statistics
it was trained with, frozen. :class:`Expert` folds the normalisation in, so
``expert.predict(raw_obs)`` works on plain env observations.

Shipped experts live in ``ifo_kit/pretrained/<env_id>/``:
``policy.zip`` (SB3 PPO: ``stable_baselines3.PPO.load`` reads it; the optimiser's
hyperparameters but not its moments), ``obs_norm.npz`` (mean, var, clip, epsilon) and
``meta.json`` (command, seed, steps, measured return). SB3's ``predict`` on such a zip
takes *normalised* observations, clip((obs - mean) / sqrt(var + epsilon), +-clip_obs) as
float32 (:meth:`Expert.normalize`); :meth:`Expert.predict` applies it to raw ones.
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
    """The domain table's PPO settings as SB3 arguments: ``"lin_X"`` learning rates
    (RL-Zoo's notation) become a schedule annealed linearly from X to 0."""
    kwargs = dict(table)
    rate = kwargs.get("learning_rate")
    if isinstance(rate, str):
        if not rate.startswith("lin_"):
            raise ValueError(f"learning rate {rate!r}: use a number or 'lin_<number>'")
        start = float(rate[4:])
        kwargs["learning_rate"] = lambda progress_remaining: progress_remaining * start
    return kwargs


def policy_kwargs_for(spec) -> dict:
    """The domain's ``policy_kwargs`` (``DomainSpec.policy_kwargs``, plain data) as SB3's
    ``policy_kwargs``: an ``"activation"`` name ("relu" or "tanh") becomes ``activation_fn``
    (the torch module class), and a ``net_arch`` dict (``{"pi": [256, 256], "vf": [256,
    256]}``) gets fresh lists; every other key passes through unchanged."""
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
        policy: the SB3 ``ActorCriticPolicy`` (no optimiser, no algorithm).
        obs_mean, obs_var: VecNormalize running statistics, shape (obs_dim,).
        clip_obs: VecNormalize observation clip.
        epsilon: VecNormalize epsilon.
        meta: provenance (command, seed, steps, measured return).
        zip_data: SB3's saved attributes (spaces, policy class and kwargs), for saving.
        observation: what the policy reads, "state" or "pixels" (``make_env``'s argument).
            Pixel policies are not normalised (``obs_mean`` is None).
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
        """12 hex digits of a SHA-256 over the policy's parameters and the normalisation
        statistics: which expert made a set of demos, recorded in the demo file and in
        every result row, so rows of a replaced expert are never mixed with new ones."""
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
        """VecNormalize's transform: clip((obs - mean) / sqrt(var + eps), +-clip);
        the identity for policies trained without normalisation (pixels)."""
        if self.obs_mean is None:
            return obs
        normed = (np.asarray(obs, dtype=np.float64) - self.obs_mean) / np.sqrt(
            self.obs_var + self.epsilon)
        return np.clip(normed, -self.clip_obs, self.clip_obs).astype(np.float32)

    def predict(self, obs: np.ndarray, state=None, episode_start: np.ndarray | None = None,
                deterministic: bool = True):
        """SB3's ``predict`` contract, over *raw* observations.

        Args:
            obs: (obs_dim,) one observation or (n_envs, obs_dim) a batch, as the env
                returns it (not normalised); pixel experts: (4, 64, 64) or a batch.
            state: recurrent state (SB3's argument; the MLP/CNN policies have none).
            episode_start: (n_envs,) bools, SB3's argument for recurrent policies.
            deterministic: the mean action instead of a sample.

        Returns:
            (action, state): action (act_dim,) or (n_envs, act_dim), clipped to the
            action space; state as SB3 returns it (``None`` here), so
            ``stable_baselines3.common.evaluation.evaluate_policy`` accepts an Expert.
        """
        return self.policy.predict(self.normalize(obs), state=state,
                                   episode_start=episode_start, deterministic=deterministic)

    def save(self, directory: str | os.PathLike) -> Path:
        """Write policy.zip, obs_norm.npz, meta.json.

        policy.zip is SB3's format, complete enough for ``PPO.load`` (``SAC.load`` for a
        ``SACPolicy``): the policy's parameters, SB3's saved attributes and every
        optimiser state dict SB3 expects beside them (:func:`sb3_optimizer_states`: the
        hyperparameters, no moments). Saving creates no network and draws no random
        number, so it can run inside a training run without changing it.
        """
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
            with open(tmp, "wb") as handle:  # a file object: SB3 adds no ".zip" suffix
                save_to_zip_file(handle, data=self.zip_data, params=params)

        def write_norm(tmp: Path) -> None:
            with open(tmp, "wb") as handle:  # a file object: NumPy adds no ".npz" suffix
                np.savez(handle, **norm)

        atomic_write(directory / "policy.zip", write_policy)
        atomic_write(directory / "obs_norm.npz", write_norm)
        if self.meta is not None:
            atomic_write_json(directory / "meta.json", self.meta)
        return directory


def sb3_optimizer_states(policy, zip_data: dict) -> dict:
    """The optimiser state dicts SB3's ``load`` requires beside ``"policy"`` (its
    ``_get_torch_save_params``), each with its hyperparameters and an empty ``state``
    (no Adam moments: a shipped policy is for acting; training from it starts from a
    fresh optimiser).

    Args:
        policy: an SB3 ``ActorCriticPolicy`` (PPO) or ``SACPolicy``.
        zip_data: SB3's saved attributes (``Expert.zip_data``); SAC's ``ent_coef`` there
            says whether SAC tunes the entropy coefficient with an optimiser of its own.

    Returns:
        PPO: ``{"policy.optimizer": ...}``; SAC: ``{"actor.optimizer": ...,
        "critic.optimizer": ...}`` and, with ``ent_coef="auto..."``,
        ``"ent_coef_optimizer"`` (Adam over one parameter, as SAC builds it).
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
    """Rebuild the SB3 policy from a zip, with or without optimiser state."""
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
    """Load a shipped expert by env id, or any expert directory written by :meth:`Expert.save`."""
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
    """Why there is no expert for ``name`` and what to do: train one for a gymnasium id
    the kit supports, or correct the spelling of an id gymnasium does not have."""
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

    Observations and rewards are normalised with VecNormalize (as RL-Zoo's
    ``normalize: true``); the statistics are frozen into the returned :class:`Expert`.
    A checkpoint (model + VecNormalize) is written to ``out_dir/checkpoints`` every
    ``checkpoint_every`` steps; rerunning with the same ``out_dir`` resumes from the
    latest one.

    Args:
        env_id: gymnasium id.
        steps: total env steps; ``None`` takes the domain table's budget for ``profile``.
        seed: seeds PPO, the env and torch; ``None`` = the domain table's ``expert_seed``,
            which reproduces the shipped expert.
        out_dir: where checkpoints, ``progress.csv`` and the final expert go; ``None``
            keeps everything in memory except nothing is resumable.
        eval_episodes: deterministic episodes for the return stored in ``meta``.
        threads: torch CPU threads while training (the caller's count is restored after).
            A seed repeats only at the same count; 1 is the CLI's default, with which
            the shipped experts were trained.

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
    """:func:`train_expert` after its arguments are checked, inside its thread count."""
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

    def make():
        return Monitor(make_env(env_id))

    venv = DummyVecEnv([make])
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
