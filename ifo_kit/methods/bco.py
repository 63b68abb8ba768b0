"""BCO baseline: Behavioural Cloning from Observation (Torabi, Warnell, Stone 2018).

BCO learns the imitator's own inverse dynamics from interaction it runs itself, labels
the expert's transitions with actions, and clones those labels. Every network reads
64x64 frames (no proprioception). With x_t = (o_{t-2}, .., o_{t+1}) the (4, 64, 64)
stack of transition t (``envs.frame_stacks``) and y_t = (o_{t-3}, .., o_t) what the
policy saw before acting (``PixelObservation``)::

    inverse dynamics   L_M(psi)    = E_{(x, a) ~ D_explore} || M_psi(x) - a ||^2
    demo labels        a_hat_t     = M_psi(x^demo_t)
    cloning            L_pi(theta) = E_t || pi_theta(y^demo_t) - a_hat_t ||^2

    N_pre = steps / (1 + alpha * iterations); D_explore <- N_pre exploration steps
    for round k = 0 .. iterations:
        if k > 0: D_explore += alpha * N_pre steps of pi_theta        # BCO(alpha)
        fit M on D_explore; label the demos; fit pi on them; evaluate pi

M and pi are Nature-DQN CNNs with a tanh head scaled to [low, high]; each fit keeps the
epoch with the lowest loss on a held-out tail (``validation_fraction``, ``patience``).
``exploration="multiscale"`` (the default) draws one Gaussian std per episode,
log-uniformly in [min_action_scale, max_action_scale] x half-range; ``"uniform"`` is
BCO's original uniform box. :func:`label_quality` measures M against the expert's true
actions (which BCO never reads). Measurements behind the options and the method's
pitfalls: ``docs/implementation_notes.md`` (BCO). BCO has no learned reward, so the
survival-bias controls do not apply. Options: :class:`BCOOptions`; the total env
interaction is ``config.steps``. The exploration is kept as distinct frames
(``methods.frame_stacks``), and a stopped run resumes exactly from its folder (:func:`run`).
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn

from ifo_kit.methods.collect_progress import CollectProgress, save_interval
from ifo_kit.methods.frame_stacks import FrameStacks, FrameStacksBuilder
from ifo_kit.methods.options import MethodOptions
from ifo_kit.nets import batched_inference, nature_cnn, to_unit_float

EXPLORATIONS = ("multiscale", "uniform")
INPUTS = ("frames", "frames+differences")


@dataclass
class BCOOptions(MethodOptions):
    """BCO's settings (``config.method_options``); unknown keys are refused."""

    #: BCO(alpha) policy steps per round, as a fraction of the exploration steps
    alpha: float = 0.0
    #: BCO(alpha) rounds after the first; None = 3 when alpha > 0, else 0
    iterations: int | None = None
    #: "multiscale" (one log-uniform Gaussian std per episode) or "uniform"
    exploration: str = "multiscale"
    #: smallest / largest exploration std, as a fraction of the action half-range
    min_action_scale: float = 0.001
    max_action_scale: float = 1.0
    #: most passes over the data per fit; stop after ``patience`` epochs without a new best
    epochs: int = 30
    patience: int = 5
    #: fraction of each fit's data (its last transitions) held out; 0 = no validation
    validation_fraction: float = 0.1
    batch_size: int = 64
    learning_rate: float = 1e-3
    #: "frames" (the 4-frame stack) or "frames+differences" (plus o_{k+1} - o_k, 7 channels)
    inputs: str = "frames"

    def __post_init__(self):
        self._require(self.alpha >= 0, f"alpha must be >= 0, got {self.alpha}")
        if self.iterations is None:
            self.iterations = 3 if self.alpha > 0 else 0
        self._require(self.iterations >= 0, f"iterations must be >= 0, got {self.iterations}")
        self._require(self.exploration in EXPLORATIONS,
                      f"exploration must be one of {EXPLORATIONS}, got {self.exploration!r}")
        self._require(0 < self.min_action_scale <= self.max_action_scale,
                      "need 0 < min_action_scale <= max_action_scale, got "
                      f"{self.min_action_scale}, {self.max_action_scale}")
        self._require(self.epochs >= 1 and self.patience >= 1 and self.batch_size >= 1,
                      "epochs, patience and batch_size must be >= 1")
        self._require(0 <= self.validation_fraction < 1,
                      f"validation_fraction must be in [0, 1), got {self.validation_fraction}")
        self._require(self.inputs in INPUTS,
                      f"inputs must be one of {INPUTS}, got {self.inputs!r}")


def with_differences(stacks: torch.Tensor) -> torch.Tensor:
    """(B, 4, H, W) frames in [0, 1] -> (B, 7, H, W): the frames, then o_{k+1} - o_k for
    k = 0, 1, 2 (in [-1, 1]; 0 wherever nothing moved)."""
    return torch.cat([stacks, stacks[:, 1:] - stacks[:, :-1]], dim=1)


class StackRegressor(nn.Module):
    """CNN: (B, 4, 64, 64) uint8 -> (B, act_dim) actions in [low, high] (tanh-scaled);
    both the inverse dynamics model and the cloned policy. ``inputs``: see :data:`INPUTS`."""

    def __init__(self, low: np.ndarray, high: np.ndarray, inputs: str = "frames"):
        super().__init__()
        if inputs not in INPUTS:
            raise ValueError(f"inputs must be one of {INPUTS}, got {inputs!r}")
        low, high = np.asarray(low, np.float32), np.asarray(high, np.float32)
        self.inputs = inputs
        self.net = nature_cnn(7 if inputs == "frames+differences" else 4, len(low), hidden=256)
        self.register_buffer("centre", torch.as_tensor((high + low) / 2))
        self.register_buffer("half_range", torch.as_tensor((high - low) / 2))

    def forward(self, stacks) -> torch.Tensor:
        x = to_unit_float(stacks)
        if self.inputs == "frames+differences":
            x = with_differences(x)
        return self.centre + self.half_range * torch.tanh(self.net(x))


@dataclass
class FitResult:
    """Per-epoch mean losses of one fit; the model keeps the weights of ``best_epoch``."""

    train_losses: list[float] = field(default_factory=list)
    val_losses: list[float] = field(default_factory=list)  # empty without validation
    best_epoch: int = 0  # 0-based

    @property
    def best_val_loss(self) -> float | None:
        return self.val_losses[self.best_epoch] if self.val_losses else None

    @property
    def best_train_loss(self) -> float:
        return self.train_losses[self.best_epoch]


def split_tail(n: int, validation_fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """Train and validation indices of n time-ordered transitions (the last
    ``validation_fraction`` held out)."""
    n_val = int(round(n * validation_fraction)) if n > 1 else 0
    n_val = min(max(n_val, 1 if validation_fraction > 0 and n > 1 else 0), n - 1)
    return np.arange(n - n_val), np.arange(n - n_val, n)


def mse(model: nn.Module, inputs, targets: torch.Tensor, rows: np.ndarray | None = None
        ) -> float:
    """Mean squared error of ``model`` on ``inputs[rows]`` against ``targets[rows]`` (all
    rows by default; no gradients, chunked, so ``inputs`` may be a ``FrameStacks``)."""
    rows = np.arange(len(inputs)) if rows is None else np.asarray(rows)
    outputs = batched_inference(lambda chunk: model(inputs[chunk]), rows)
    return (outputs - targets[rows]).pow(2).mean().item()


def fit(model: nn.Module, inputs: np.ndarray, targets: np.ndarray, epochs: int,
        batch_size: int, learning_rate: float, rng: np.random.Generator,
        validation_fraction: float = 0.0, patience: int | None = None,
        on_epoch: Callable[[dict], None] | None = None,
        resume: dict | None = None) -> FitResult:
    """Minibatch MSE regression of ``targets`` (N, act_dim) on ``inputs`` (N, ...: an
    array, or anything indexed as one, e.g. ``FrameStacks``); with
    ``validation_fraction > 0`` stops after ``patience`` epochs without a new best held-out
    loss and restores the best epoch's weights.

    ``on_epoch(state)`` is called after every epoch the fit goes on from, with what the
    rest of the fit depends on (the weights, Adam's state, the best epoch's weights, the
    losses, ``rng``'s state); a fit passed that ``state`` as ``resume`` continues with the
    next epoch, as the uninterrupted fit would."""
    targets = torch.as_tensor(targets, dtype=torch.float32)
    train, val = split_tail(len(inputs), validation_fraction)
    optimizer = torch.optim.Adam(model.parameters(), lr=learning_rate)
    result, best_state, first = FitResult(), None, 0
    if resume is not None:
        model.load_state_dict(resume["model"])
        optimizer.load_state_dict(resume["optimizer"])
        best_state = resume["best_state"]
        result = FitResult(list(resume["train_losses"]), list(resume["val_losses"]),
                           resume["best_epoch"])
        rng.bit_generator.state = resume["rng"]
        first = resume["epoch"] + 1
    for epoch in range(first, epochs):
        model.train()
        order, total = train[rng.permutation(len(train))], 0.0
        for start in range(0, len(order), batch_size):
            batch = np.sort(order[start:start + batch_size])  # sorted: faster gather
            loss = (model(inputs[batch]) - targets[batch]).pow(2).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += loss.item() * len(batch)
        result.train_losses.append(total / len(order))
        model.eval()
        if not len(val):
            result.best_epoch = epoch
        else:
            result.val_losses.append(mse(model, inputs, targets, val))
            if (result.val_losses[-1] <= result.val_losses[result.best_epoch]
                    or best_state is None):
                result.best_epoch, best_state = epoch, copy.deepcopy(model.state_dict())
            elif patience is not None and epoch - result.best_epoch >= patience:
                break
        if on_epoch is not None and epoch + 1 < epochs:
            on_epoch({"epoch": epoch, "model": model.state_dict(),
                      "optimizer": optimizer.state_dict(), "best_state": best_state,
                      "train_losses": result.train_losses, "val_losses": result.val_losses,
                      "best_epoch": result.best_epoch, "rng": rng.bit_generator.state})
    if best_state is not None:
        model.load_state_dict(best_state)
    model.eval()
    return result


def policy_inputs(frames: np.ndarray) -> np.ndarray:
    """What the policy saw before action t: (o_{t-3}, .., o_t), clamped at 0; (T, 4, H, W)
    for an episode's T+1 frames (the same stacks ``PixelObservation`` returns)."""
    t = np.arange(len(frames) - 1)
    return frames[np.clip(t[:, None] + np.array([-3, -2, -1, 0]), 0, None)]


def label_demos(inverse_dynamics: StackRegressor, videos) -> tuple[np.ndarray, np.ndarray]:
    """Demo policy inputs y_t (N, 4, 64, 64) and their inferred actions a_hat_t
    (N, act_dim), N = total transitions of ``videos``."""
    from ifo_kit.envs import frame_stacks

    inverse_dynamics.eval()
    actions = [batched_inference(inverse_dynamics, frame_stacks(v)).numpy() for v in videos]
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


class MultiScaleExploration:
    """Gaussian exploration around the box's centre, one std per episode (log-uniform)."""

    def __init__(self, low, high, min_scale: float, max_scale: float,
                 rng: np.random.Generator):
        self.low, self.high = np.asarray(low, np.float32), np.asarray(high, np.float32)
        self.log_scales = np.log([min_scale, max_scale])
        self.rng = rng
        self.sigma = None
        self.new_episode()

    def new_episode(self) -> None:
        scale = np.exp(self.rng.uniform(*self.log_scales))
        self.sigma = scale * (self.high - self.low) / 2

    def predict(self, obs, deterministic: bool = False):
        noise = self.sigma * self.rng.standard_normal(self.low.shape)
        return np.clip((self.high + self.low) / 2 + noise, self.low, self.high), None

    def get_state(self) -> dict:
        """What the next actions depend on: the RNG and this episode's std."""
        return {"rng": self.rng.bit_generator.state, "sigma": self.sigma}

    def set_state(self, state: dict) -> None:
        from ifo_kit.env_state import from_plain

        self.rng.bit_generator.state = state["rng"]
        self.sigma = np.asarray(from_plain(state["sigma"]), dtype=self.sigma.dtype)


class UniformExploration:
    """Uniform random actions over the box (BCO's original exploration)."""

    def __init__(self, low, high, rng: np.random.Generator):
        self.low, self.high, self.rng = np.asarray(low), np.asarray(high), rng

    def predict(self, obs, deterministic: bool = False):
        return self.rng.uniform(self.low, self.high).astype(np.float32), None

    def get_state(self) -> dict:
        return {"rng": self.rng.bit_generator.state}

    def set_state(self, state: dict) -> None:
        self.rng.bit_generator.state = state["rng"]


def exploration_policy(options: BCOOptions, low, high, seed: int):
    rng = np.random.default_rng([seed, 1])
    if options.exploration == "uniform":
        return UniformExploration(low, high, rng)
    return MultiScaleExploration(low, high, options.min_action_scale,
                                 options.max_action_scale, rng)


def collect(env_id: str, policy, steps: int, seed: int,
            progress: CollectProgress | None = None, progress_bar: bool = False):
    """Run ``policy`` (None = uniform ``action_space.sample``) for ``steps`` steps, calling
    its ``new_episode()`` (if any) at every reset.

    With ``progress``, the collect is saved every ``progress.every`` steps and a saved one
    is resumed: the env, the policy's RNG (its ``get_state``/``set_state``, if any) and
    the frames go on as the uninterrupted collect's.

    Returns:
        frame stacks x_t, a ``FrameStacks`` indexed as a (steps, 4, 64, 64) uint8 array
        (each distinct frame kept once: 4 KB a step, not 16), and actions a_t
        (steps, act_dim) float32.
    """
    from tqdm.auto import tqdm

    from ifo_kit.env_state import env_state, set_env_state
    from ifo_kit.envs import make_env

    env = make_env(env_id, observation="pixels")
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    stacks, actions, episode, done = FrameStacksBuilder(), [], 0, 0
    saved = progress.load() if progress is not None else None
    if saved is not None:
        set_env_state(env, saved["env"])
        if saved["policy"] is not None:
            policy.set_state(saved["policy"])
        stacks, actions, episode, done = (saved["builder"], saved["actions"],
                                          saved["episode"], saved["steps"])
        obs = saved["obs"]
        print(f"resuming the collect from {progress.path} at step {done:,} of {steps:,}")
    bar = tqdm(total=steps, initial=done, desc=f"exploring {env_id}", unit="step",
               disable=not progress_bar, mininterval=2.0)
    for done in range(done + 1, steps + 1):
        action = env.action_space.sample() if policy is None else policy.predict(obs)[0]
        obs, _, terminated, truncated, info = env.step(action)
        stacks.add(info["frame_stack"])
        actions.append(np.asarray(action, dtype=np.float32).reshape(-1))
        if terminated or truncated:
            episode += 1
            obs, _ = env.reset(seed=seed + episode)
            stacks.new_episode()
            if hasattr(policy, "new_episode"):
                policy.new_episode()
        if progress is not None and progress.due(done, steps):
            progress.save(done, stacks, actions, {
                "episode": episode, "obs": obs, "env": env_state(env),
                "policy": policy.get_state() if hasattr(policy, "get_state") else None})
        bar.update()
    bar.close()
    env.close()
    return stacks.build(), np.stack(actions)


#: the run folder's files: the resumable state, and each round's exploration data
CHECKPOINT = "checkpoint.pt"
EXPLORATION = "exploration_{round}.npz"


def run(config, video, out_dir: Path, profile: str = "quick", progress_bar: bool = True,
        **kwargs) -> dict:
    """Explore, fit the inverse model, label the demos, clone; BCO(alpha) rounds.

    The run resumes where it was stopped, as the uninterrupted run goes on: each round's
    exploration is saved part by part while it is collected
    (``methods.collect_progress``), then whole (``exploration_K.npz``, deleted when the
    run ends), and ``checkpoint.pt`` after every epoch of either fit holds the weights,
    the fit's state, the RNGs and the curve so far.

    Args:
        config: the run's ImitationConfig; ``config.method_options`` -> :class:`BCOOptions`.
        video: VideoDemos of the expert (frames only).
        out_dir: run folder; gets ``policy.pt``, ``result.json`` and ``checkpoint.pt``.
        **kwargs: the adversarial loop's arguments, unused here.

    Returns:
        the result record; curve points also hold the fits' best losses and epochs.

    Raises:
        ValueError: ``out_dir``'s checkpoint belongs to another run (BCO's steps may not
            grow: they are its exploration), or a round's exploration file is missing.
    """
    from ifo_kit.envs import make_env
    from ifo_kit.evaluation import FINAL_EVAL_SEED, evaluate
    from ifo_kit.methods.runner import WallClock
    from ifo_kit.runs import (atomic_write, atomic_write_json, demo_camera, demo_expert,
                              result_record, rng_state, run_identity, safe_score,
                              save_checkpoint, set_rng_state)

    if config.control is not None:
        raise ValueError("BCO has no learned reward, so the survival-bias controls do not "
                         "apply to it")
    options = BCOOptions.from_dict(config.method_options)
    out_dir.mkdir(parents=True, exist_ok=True)
    clock, identity = WallClock(), run_identity(config, video)
    saved = _open_checkpoint(out_dir / CHECKPOINT, identity)
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    space = make_env(config.env_id).action_space
    low, high = space.low.astype(np.float32), space.high.astype(np.float32)
    explore = int(config.steps / (1 + options.alpha * options.iterations))
    position = saved["position"] if saved else {"round": 0, "stage": "inverse_dynamics",
                                                "fit": None}
    data = {}   # round -> (stacks, actions); a resumed run reads a round when a fit needs it

    def explore_round(round_: int, policy, steps: int, seed: int) -> tuple:
        """Collect round ``round_``'s exploration, saved part by part as it goes, then
        whole (``EXPLORATION``)."""
        progress = CollectProgress(out_dir, f"exploration_{round_}",
                                   {"round": round_, "steps": steps, "seed": seed},
                                   save_interval(steps), identity)
        stacks, actions = collect(config.env_id, policy, steps, seed, progress, progress_bar)
        explored = _save_exploration(out_dir, round_, stacks, actions)
        progress.clear()
        return explored

    if not saved:
        data[0] = explore_round(0, exploration_policy(options, low, high, config.seed),
                                explore, config.seed)
    inverse_dynamics = StackRegressor(low, high, options.inputs)
    policy_model = StackRegressor(low, high, options.inputs)
    curve, env_steps, idm_fit = [], explore, None
    if saved:
        inverse_dynamics.load_state_dict(saved["inverse_dynamics"])
        policy_model.load_state_dict(saved["policy"])
        curve, env_steps, idm_fit = saved["curve"], saved["env_steps"], saved["idm_fit"]
        rng.bit_generator.state = saved["fit_rng"]
        set_rng_state(saved["rng"])
        clock.prior = saved["wall_seconds"]
        print(f"resuming from {out_dir / CHECKPOINT} at round {position['round'] + 1}, "
              f"{position['stage'].replace('_', ' ')}"
              + (f" epoch {position['fit']['epoch'] + 2}" if position["fit"] else ""))

    def save(round_: int, stage: str, fit_state: dict | None = None) -> None:
        save_checkpoint(out_dir / CHECKPOINT, {
            "identity": identity, "position": {"round": round_, "stage": stage,
                                               "fit": fit_state},
            "inverse_dynamics": inverse_dynamics.state_dict(),
            "policy": policy_model.state_dict(), "curve": curve, "env_steps": env_steps,
            "idm_fit": idm_fit, "fit_rng": rng.bit_generator.state, "rng": rng_state(),
            "wall_seconds": clock()})

    if not saved:
        save(0, "inverse_dynamics")
    fit_args = (options.epochs, options.batch_size, options.learning_rate, rng,
                options.validation_fraction, options.patience)
    for iteration in range(position["round"], options.iterations + 1):
        here = iteration == position["round"]
        stage = position["stage"] if here else "explore"
        fit_state = position["fit"] if here else None
        if stage == "explore":  # BCO(alpha): post-demonstration interaction with the policy
            more = int(options.alpha * explore)
            data[iteration] = explore_round(iteration, PixelPolicy(policy_model), more,
                                            config.seed + 7919 * iteration)
            env_steps += more
            stage = "inverse_dynamics"
            save(iteration, stage)
        if stage == "inverse_dynamics":
            for k in range(iteration + 1):   # every round so far: BCO(alpha) refits on all
                if k not in data:
                    data[k] = _load_exploration(out_dir, k)
            stacks, actions = _join([data[k] for k in range(iteration + 1)])
            idm = fit(inverse_dynamics, stacks, actions, *fit_args, resume=fit_state,
                      on_epoch=lambda state: save(iteration, "inverse_dynamics", state))
            del stacks, actions
            idm_fit, fit_state = _fit_summary(idm), None
            save(iteration, "policy")
        idm = FitResult(**idm_fit)
        demo_inputs, demo_actions = label_demos(inverse_dynamics, video.videos)
        bc = fit(policy_model, demo_inputs, demo_actions, *fit_args, resume=fit_state,
                 on_epoch=lambda state: save(iteration, "policy", state))
        result = evaluate(PixelPolicy(policy_model), config.env_id, config.curve_episodes,
                          seed=500_000 + iteration)
        curve.append({"iteration": iteration + 1, "env_steps": env_steps,
                      "true_return": result.mean,
                      "normalized_return": safe_score(config.env_id, result.mean),
                      "inverse_dynamics_loss": idm.best_train_loss,
                      "inverse_dynamics_val_loss": idm.best_val_loss,
                      "inverse_dynamics_epochs": len(idm.train_losses),
                      "bc_loss": bc.best_train_loss, "bc_val_loss": bc.best_val_loss,
                      "bc_epochs": len(bc.train_losses),
                      "label_mean_abs": float(np.abs(demo_actions).mean()),
                      "loop_seconds": round(clock(), 2)})
        save(iteration + 1, "explore")
    del data
    checkpoint = {"policy": policy_model.state_dict(),
                  "inverse_dynamics": inverse_dynamics.state_dict(),
                  "low": low.tolist(), "high": high.tolist(), "options": options.to_dict()}
    atomic_write(out_dir / "policy.pt", lambda path: torch.save(checkpoint, path))
    evaluation = evaluate(PixelPolicy(policy_model), config.env_id, config.eval_episodes,
                          seed=FINAL_EVAL_SEED)
    record = result_record(config, video.n_episodes, profile, evaluation, env_steps,
                           options.iterations + 1, clock(), curve,
                           expert=demo_expert(video),
                           expert_camera=demo_camera(video))
    atomic_write_json(out_dir / "result.json", record)
    for path in out_dir.glob(EXPLORATION.format(round="*")):
        path.unlink()   # 4 GB a round at 1M steps; the checkpoint no longer needs them
    return record


def _open_checkpoint(path: Path, identity: dict) -> dict | None:
    """The BCO checkpoint at ``path`` if there is one and it is this run's, else None."""
    from ifo_kit.runs import check_same_run, load_checkpoint

    if not path.exists():
        return None
    saved = load_checkpoint(path, required=("identity", "position"))
    check_same_run(saved["identity"], identity, path)
    if saved["identity"]["config.steps"] != identity["config.steps"]:
        raise ValueError(f"{path} is of a BCO run of {saved['identity']['config.steps']} "
                         f"steps, asked for {identity['config.steps']}: BCO's steps are its "
                         "exploration, so they cannot grow; use another out_dir")
    return saved


def _save_exploration(out_dir: Path, round_: int, stacks, actions) -> tuple:
    """Write one round's exploration (``EXPLORATION``) before the checkpoint names it."""
    from ifo_kit.files import atomic_write

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as handle:
            np.savez(handle, frames=stacks.frames, index=stacks.index, actions=actions)
    atomic_write(out_dir / EXPLORATION.format(round=round_), write)
    return stacks, actions


def _load_exploration(out_dir: Path, round_: int) -> tuple:
    path = out_dir / EXPLORATION.format(round=round_)
    if not path.exists():
        raise ValueError(f"{path} is missing, and the checkpoint beside it needs it: delete "
                         f"{out_dir / CHECKPOINT} to start the run afresh")
    with np.load(path) as saved:
        return FrameStacks(saved["frames"], saved["index"]), saved["actions"]


def _join(data: list[tuple]) -> tuple:
    """The rounds' (stacks, actions), one after the other."""
    stacks, actions = data[0]
    for more_stacks, more_actions in data[1:]:
        stacks = stacks.concatenate(more_stacks)
        actions = np.concatenate([actions, more_actions])
    return stacks, actions


def _fit_summary(result: FitResult) -> dict:
    return {"train_losses": list(result.train_losses), "val_losses": list(result.val_losses),
            "best_epoch": result.best_epoch}


def load_bco_policy(run_dir) -> PixelPolicy:
    """The cloned policy of a finished BCO run folder."""
    return PixelPolicy(_load_model(run_dir, "policy"))


def load_inverse_dynamics(run_dir) -> StackRegressor:
    """The inverse dynamics model M of a finished BCO run folder (its last fit)."""
    return _load_model(run_dir, "inverse_dynamics")


def label_quality(inverse_dynamics: StackRegressor, demos) -> dict:
    """How well M labels ``demos`` (a ``DemoSet`` with privileged actions) against the true
    actions.

    Returns:
        {"correlation", "true_std", "label_std", "mean_abs_error": (act_dim,) arrays,
        "transitions": N}. A dimension whose labels (or true actions) do not vary has
        correlation NaN: a collapsed M gives ``label_std`` 0 and NaN in every dimension.
    """
    _, labels = label_demos(inverse_dynamics, demos.videos)
    true = np.concatenate(demos.privileged.actions).reshape(len(labels), -1)
    label_std, true_std = labels.std(axis=0), true.std(axis=0)
    # Pearson's r is undefined for a constant series: NaN, without numpy's divide warning
    correlation = np.array([np.corrcoef(labels[:, k], true[:, k])[0, 1]
                            if label_std[k] > 0 and true_std[k] > 0 else np.nan
                            for k in range(true.shape[1])])
    return {"correlation": correlation, "true_std": true_std, "label_std": label_std,
            "mean_abs_error": np.abs(labels - true).mean(axis=0), "transitions": len(labels)}


def _load_model(run_dir, name: str) -> StackRegressor:
    """``name`` ("policy" or "inverse_dynamics") of a run's ``policy.pt``, in eval mode."""
    path = Path(run_dir) / "policy.pt"
    try:
        state = torch.load(path, weights_only=True)
    except Exception as exc:  # noqa: BLE001 - name the file whatever torch raised
        raise ValueError(f"cannot load the BCO policy {path}: {exc.__class__.__name__}: "
                         f"{str(exc).splitlines()[0] if str(exc) else ''} (a policy.pt "
                         "written by an older kit version must be retrained)") from exc
    model = StackRegressor(np.asarray(state["low"], np.float32),
                           np.asarray(state["high"], np.float32),
                           state.get("options", {}).get("inputs", "frames"))
    model.load_state_dict(state[name])
    model.eval()
    return model
