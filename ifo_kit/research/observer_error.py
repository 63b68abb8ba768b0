"""How well does ``proprio-observer``'s observer O read the state off 64x64 video?

O (``ifo_kit.methods.observer.Observer``) maps a 4-frame stack S_k to the proprioceptive
state s_k its newest frame shows. This measures it apart from imitation: O is trained by
regression on a policy's own (stack, state) pairs for a fixed number of updates, and at
a few checkpoints its error is read per state dimension on frames it never trained on:

* ``random``: held-out frames of a uniformly random policy (other reset seeds);
* ``imitator``: held-out frames of the kit's shipped imitator (``load_imitator``);
* ``expert``: the expert's demo frames (``record_demos(load_expert(env), ...)``); their
  states are read here for the measurement only, as the method never reads them.

Two training sets: ``random`` (a random policy's pairs, what the method starts from) and
``random+imitator`` (the same plus as many of the shipped imitator's pairs, as when the
imitator's rollouts have filled the method's buffer). Per dimension: RMSE in O's units
(the training labels' per-dimension std) and R^2 = 1 - MSE / Var(s) over that set (the
fraction of the set's variance O explains; 0 = no better than the set's mean, < 0 worse).

``python -m ifo_kit.research.observer_error --csv ifo_kit/results/observer_error.csv``
writes the table (columns :data:`COLUMNS`); :func:`plot_observer_error` draws it.

Over a run (:func:`error_over_run`): a ``proprio-observer`` run keeps its O at every
learning-curve point (``curve_discriminators/step_N.pt``) beside the policy of that point
(``curve_policies/step_N``). Each kept O is read on the expert's demo frames and on fresh
frames of the same point's policy (reset seeds it never trained on), so the table shows
whether O learned to read the expert as the learner's behaviour moved towards it
(``--runs RUN_DIR ... --csv ifo_kit/results/observer_over_run.csv``; columns
:data:`OVER_RUN_COLUMNS`), and D's reward per step for both films beside it
(``observer_reward_over_run.csv`` in the same folder, :data:`OVER_RUN_REWARD_COLUMNS`).
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np

#: Walker2d-v5's 17 observation dimensions (gymnasium's order: qpos[1:], then qvel)
WALKER2D_DIMS = ("z", "angle", "thigh", "leg", "foot", "thigh_left", "leg_left",
                 "foot_left", "vel_x", "vel_z", "vel_angle", "vel_thigh", "vel_leg",
                 "vel_foot", "vel_thigh_left", "vel_leg_left", "vel_foot_left")
COLUMNS = ("env_id", "train_set", "updates", "eval_set", "dim", "dim_name", "rmse_std", "r2",
           "n_eval")
OVER_RUN_COLUMNS = ("env_id", "seed", "env_steps", "eval_set", "dim", "dim_name", "rmse_std",
                    "r2", "n_eval")
#: the kept O's of the shipped runs, read over training (:func:`error_over_run`)
OVER_RUN_TABLE = Path(__file__).resolve().parent.parent / "results" / "observer_over_run.csv"
#: episode i of the learner's held-out frames at a curve point is reset with this + i
#: (training resets with the run's seed, curve evaluations with 500_000 + iteration)
OVER_RUN_SEED = 40_000
#: D's reward per step over the same runs' points (:func:`error_over_run`'s second table)
OVER_RUN_REWARD_COLUMNS = ("env_id", "seed", "env_steps", "expert_reward", "learner_reward",
                           "expert_over_learner", "learner_score")
OVER_RUN_REWARD_TABLE = OVER_RUN_TABLE.with_name("observer_reward_over_run.csv")
#: a ``proprio-observer`` run's final policy kept to be watched beside the expert
#: (``load_expert(OBSERVER_POLICY)``; its ``meta.json`` says which run and its score)
OBSERVER_POLICY = OVER_RUN_TABLE.parent / "observer_policy" / "Walker2d-v5"


def dimension_names(env_id: str, obs_dim: int) -> list[str]:
    return list(WALKER2D_DIMS) if env_id == "Walker2d-v5" else [f"s{i}" for i in range(obs_dim)]


def per_dimension_error(observer, stacks, states) -> tuple[np.ndarray, np.ndarray]:
    """O's per-dimension (RMSE in its standardised units, R^2) on (stacks, states):
    (obs_dim,) each."""
    estimate = observer.estimate(stacks).numpy()
    truth = observer.standardise(states).numpy()
    mse = ((estimate - truth) ** 2).mean(0)
    return np.sqrt(mse), 1.0 - mse / np.maximum(truth.var(0), 1e-12)


def collect(env_id: str, train_steps: int, test_steps: int, expert_episodes: int) -> dict:
    """(stacks, states) of each training and evaluation set (the module docstring)."""
    from ifo_kit.demos import record_demos
    from ifo_kit.experts import load_expert
    from ifo_kit.imitators import load_imitator
    from ifo_kit.methods.observer import rollout_pairs, video_pairs

    imitator = load_imitator(env_id)
    demos = record_demos(load_expert(env_id), env_id, expert_episodes, seed=100_000,
                         progress=False)
    expert_stacks, _ = video_pairs(demos.videos)
    return {"train_random": rollout_pairs(env_id, None, train_steps, seed=0),
            "train_imitator": rollout_pairs(env_id, imitator, train_steps, seed=20_000),
            "random": rollout_pairs(env_id, None, test_steps, seed=10_000),
            "imitator": rollout_pairs(env_id, imitator, test_steps, seed=30_000),
            "expert": (expert_stacks, np.concatenate(demos.privileged.states).astype(np.float32))}


def measure(env_id: str = "Walker2d-v5", train_steps: int = 8192, test_steps: int = 2048,
            expert_episodes: int = 3, checkpoints=(0, 500, 1000, 2000, 3000, 5000),
            batch_size: int = 64, learning_rate: float = 3e-4, seed: int = 0) -> list[dict]:
    """Train O on each training set and read its error at each checkpoint (updates);
    returns the rows of the table (:data:`COLUMNS`)."""
    import torch

    from ifo_kit.methods.observer import Observer, fit

    data = collect(env_id, train_steps, test_steps, expert_episodes)
    train_sets = {"random": [data["train_random"]],
                  "random+imitator": [data["train_random"], data["train_imitator"]]}
    rows = []
    for name, parts in train_sets.items():
        stacks = np.concatenate([p[0] for p in parts])
        states = np.concatenate([p[1] for p in parts])
        torch.manual_seed(seed)
        rng = np.random.default_rng(seed)
        observer = Observer(states.mean(0), states.std(0))
        optimizer = torch.optim.Adam(observer.parameters(), lr=learning_rate)
        names, done, start = dimension_names(env_id, states.shape[1]), 0, time.time()
        for checkpoint in checkpoints:
            fit(observer, optimizer, stacks, states, checkpoint - done, batch_size, rng)
            done = checkpoint
            for eval_set in ("random", "imitator", "expert"):
                rmse, r2 = per_dimension_error(observer, *data[eval_set])
                rows += [{"env_id": env_id, "train_set": name, "updates": checkpoint,
                          "eval_set": eval_set, "dim": d, "dim_name": names[d],
                          "rmse_std": round(float(rmse[d]), 4), "r2": round(float(r2[d]), 4),
                          "n_eval": len(data[eval_set][0])} for d in range(len(names))]
            print(f"{name}: {checkpoint} updates ({time.time() - start:.0f} s)", flush=True)
    return rows


def kept_observers(run_dir) -> list[tuple[int, Path, Path]]:
    """(env steps, O's file, the policy's folder) of every curve point at which the run
    kept both, by env steps.

    Raises:
        FileNotFoundError: none kept (not a ``proprio-observer`` run folder)."""
    from ifo_kit.methods.runner import CURVE_DISCRIMINATORS
    from ifo_kit.research.curve_policies import kept_policies

    folder = Path(run_dir) / CURVE_DISCRIMINATORS
    kept = [(steps, folder / f"step_{steps:08d}.pt", policy)
            for steps, policy in kept_policies(run_dir)
            if (folder / f"step_{steps:08d}.pt").exists()]
    if not kept:
        raise FileNotFoundError(f"{run_dir} kept no observer beside a policy: not a "
                                "proprio-observer run folder")
    return kept


def load_observer(path, disc=None):
    """The observer O kept in a curve point's ``step_N.pt`` (``{"model": {"observer": ...,
    "discriminator": ...}}``), and with ``disc`` (the run's ``DiscriminatorConfig``) D's
    network beside it (else None): ``(O, D)``."""
    from ifo_kit.methods.observer import Observer
    from ifo_kit.rewards import FeatureDiscriminator
    from ifo_kit.runs import load_checkpoint

    weights = load_checkpoint(path, required=("model",))["model"]
    if "observer" not in weights:
        raise ValueError(f"{path} holds no observer (kept by another method's run)")
    dim = len(weights["observer"]["mean"])
    observer = Observer(np.zeros(dim), np.ones(dim))
    observer.load_state_dict(weights["observer"])
    d = None
    if disc is not None:
        d = FeatureDiscriminator(np.zeros(2 * dim), np.ones(2 * dim), disc.hidden)
        d.load_state_dict(weights["discriminator"])
        d.eval()
    return observer.eval(), d


def reward_per_step(observer, d, stacks, pairs, reward_form: str) -> float:
    """D's mean reward per transition (``reward_form``: the run's, e.g. -log D) over the
    transitions ``pairs`` ((K, 2) indices into ``stacks``), read through O."""
    import torch

    from ifo_kit.discriminator import reward_from_logits

    estimate = observer.estimate(stacks)
    features = torch.cat([estimate[pairs[:, 0]], estimate[pairs[:, 1]]], dim=1)
    with torch.no_grad():
        return float(reward_from_logits(d(features), reward_form).mean())


def run_disc_config(run_dir):
    """The ``DiscriminatorConfig`` a run folder was trained with (its checkpoint's)."""
    from ifo_kit.discriminator import DiscriminatorConfig
    from ifo_kit.methods.runner import CHECKPOINT
    from ifo_kit.runs import load_checkpoint

    config = load_checkpoint(Path(run_dir) / CHECKPOINT, required=("config",))["config"]
    return DiscriminatorConfig.from_saved(config["disc"])


def error_over_run(run_dir, env_id: str = "Walker2d-v5", seed: int = 0,
                   expert_episodes: int = 3, learner_episodes: int = 2,
                   every: int = 1) -> tuple[list[dict], list[dict]]:
    """Every ``every``-th kept (O, D) of a ``proprio-observer`` run, shown the expert's
    demo frames and ``learner_episodes`` new episodes of the same point's policy (reset
    with :data:`OVER_RUN_SEED` + i).

    Returns:
        O's error rows (:data:`OVER_RUN_COLUMNS`, ``seed`` labels the run) and D's reward
        rows, one per point: ``seed``, ``env_steps``, ``expert_reward`` and
        ``learner_reward`` (per transition, the run's reward form),
        ``expert_over_learner``, ``learner_score`` (the filmed episodes' normalised
        return), as ``plotting.plot_reward_over_training`` reads them.
    """
    from ifo_kit.demos import record_demos
    from ifo_kit.evaluation import normalized_score
    from ifo_kit.experts import load_expert
    from ifo_kit.methods.observer import video_pairs

    disc = run_disc_config(run_dir)

    def film(policy, episodes, reset_seed):
        demos = record_demos(policy, env_id, episodes, seed=reset_seed, progress=False)
        stacks, pairs = video_pairs(demos.videos)
        return (stacks, np.concatenate(demos.privileged.states).astype(np.float32), pairs,
                float(np.mean(normalized_score(env_id, demos.returns))))

    expert = film(load_expert(env_id), expert_episodes, 100_000)
    errors, rewards, start = [], [], time.time()
    for steps, kept_file, policy_dir in kept_observers(run_dir)[::every]:
        observer, d = load_observer(kept_file, disc)
        films = {"expert": expert,
                 "learner": film(load_expert(policy_dir), learner_episodes, OVER_RUN_SEED)}
        names = dimension_names(env_id, len(observer.mean))
        paid = {}
        for name, (stacks, states, pairs, _) in films.items():
            rmse, r2 = per_dimension_error(observer, stacks, states)
            errors += [{"env_id": env_id, "seed": seed, "env_steps": steps, "eval_set": name,
                        "dim": k, "dim_name": names[k], "rmse_std": round(float(rmse[k]), 4),
                        "r2": round(float(r2[k]), 4), "n_eval": len(stacks)}
                       for k in range(len(names))]
            paid[name] = reward_per_step(observer, d, stacks, pairs, disc.reward_form)
        rewards.append({"env_id": env_id, "seed": seed, "env_steps": steps,
                        "expert_reward": round(paid["expert"], 5),
                        "learner_reward": round(paid["learner"], 5),
                        "expert_over_learner": round(paid["expert"] / paid["learner"], 4)
                        if paid["learner"] > 0 else float("nan"),
                        "learner_score": round(films["learner"][3], 4)})
        print(f"{run_dir}: step {steps} ({time.time() - start:.0f} s)", flush=True)
    return errors, rewards


def write_csv(rows: list[dict], path, columns=COLUMNS) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
    return path


def load_table(path=None):
    """The table as a pandas DataFrame (default: the shipped ``results/observer_error.csv``)."""
    import pandas as pd

    return pd.read_csv(path or Path(__file__).resolve().parent.parent / "results"
                       / "observer_error.csv")


def plot_observer_error(table=None, train_set: str = "random+imitator", ax=None):
    """R^2 per state dimension at the last checkpoint, one bar group per evaluation set;
    returns the axes."""
    import matplotlib.pyplot as plt

    table = load_table() if table is None else table
    rows = table[(table.train_set == train_set) & (table.updates == table.updates.max())]
    sets = list(dict.fromkeys(rows.eval_set))
    names = list(dict.fromkeys(rows.dim_name))
    ax = ax or plt.subplots(figsize=(10, 3.5))[1]
    width = 0.8 / len(sets)
    for k, eval_set in enumerate(sets):
        r2 = rows[rows.eval_set == eval_set].set_index("dim_name").loc[names, "r2"]
        ax.bar(np.arange(len(names)) + (k - (len(sets) - 1) / 2) * width,
               np.clip(r2.to_numpy(), -1, 1), width, label=eval_set)
    ax.axhline(0, color="black", linewidth=0.8)
    ax.set_xticks(np.arange(len(names)), names, rotation=60, ha="right")
    ax.set_ylim(-1, 1)
    ax.set_ylabel("R$^2$ (clipped at -1)")
    ax.set_title(f"observer O trained on {train_set} frames, "
                 f"{int(rows.updates.max())} updates: R$^2$ per dimension")
    ax.legend(title="frames", fontsize=8)
    return ax


def observer_error_figure(table=None):
    """Both training sets, one panel each (:func:`plot_observer_error`); returns the
    Figure."""
    import matplotlib.pyplot as plt

    table = load_table() if table is None else table
    sets = list(dict.fromkeys(table.train_set))
    fig, axes = plt.subplots(len(sets), 1, figsize=(10, 3.2 * len(sets)), sharex=True,
                             squeeze=False)
    for ax, train_set in zip(axes[:, 0], sets):
        plot_observer_error(table, train_set, ax)
    fig.tight_layout()
    return fig


def run_seed(run_dir) -> int:
    """The seed a run folder was trained with (its checkpoint's identity)."""
    from ifo_kit.methods.runner import CHECKPOINT
    from ifo_kit.runs import load_checkpoint

    return int(load_checkpoint(Path(run_dir) / CHECKPOINT, required=("identity",))
               ["identity"]["config.seed"])


def load_over_run(path=None, rewards: bool = False):
    """The over-training table as a DataFrame (default :data:`OVER_RUN_TABLE`; with
    ``rewards``, :data:`OVER_RUN_REWARD_TABLE`)."""
    import pandas as pd

    return pd.read_csv(path or (OVER_RUN_REWARD_TABLE if rewards else OVER_RUN_TABLE))


def plot_error_over_run(table=None, axes=None):
    """R^2 over training, the median over O's position dimensions (qpos) and over its
    velocity dimensions (qvel), one line per run; a panel per frame set (the expert's,
    the learner's own). Returns the axes."""
    import matplotlib.pyplot as plt

    table = load_over_run() if table is None else table
    sets = list(dict.fromkeys(table.eval_set))
    if axes is None:
        axes = plt.subplots(1, len(sets), figsize=(5 * len(sets), 3.3), sharey=True)[1]
    velocity = table.dim_name.str.startswith("vel_")
    for ax, eval_set in zip(np.atleast_1d(axes), sets):
        for (kind, style), part in zip((("positions", "-"), ("velocities", ":")),
                                       (table[~velocity], table[velocity])):
            for k, (seed, run) in enumerate(part[part.eval_set == eval_set].groupby("seed")):
                median = run.groupby("env_steps")["r2"].median()
                ax.plot(median.index, median.clip(-1, 1), style, color=f"C{k}",
                        label=f"seed {seed}, {kind}")
        ax.axhline(0, color="black", linewidth=0.8)
        ax.set_ylim(-1, 1)
        ax.set_xlabel("env steps")
        ax.set_title(f"O read on the {eval_set}'s frames")
    np.atleast_1d(axes)[0].set_ylabel("median R$^2$ (clipped at -1)")
    np.atleast_1d(axes)[-1].legend(fontsize=7)
    return axes


def main(argv=None) -> int:
    import pandas as pd
    import torch

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="Walker2d-v5")
    parser.add_argument("--csv", required=True)
    parser.add_argument("--updates", type=int, nargs="+", default=[0, 500, 1000, 2000, 3000, 5000])
    parser.add_argument("--figure", default=None, help="also draw the R^2 figure into this PNG")
    parser.add_argument("--plot-only", action="store_true",
                        help="measure nothing: draw --figure from the existing --csv")
    parser.add_argument("--runs", nargs="+", default=None,
                        help="proprio-observer run folders: read their kept O's over training "
                             "instead (error_over_run)")
    parser.add_argument("--every", type=int, default=1, help="with --runs: every N-th point")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    if args.runs:
        if not args.plot_only:
            errors, rewards = [], []
            for run in args.runs:
                e, r = error_over_run(run, args.env, seed=run_seed(run), every=args.every)
                errors, rewards = errors + e, rewards + r
            reward_table = Path(args.csv).with_name(OVER_RUN_REWARD_TABLE.name)
            print(f"written to {write_csv(errors, args.csv, OVER_RUN_COLUMNS)} and "
                  f"{write_csv(rewards, reward_table, OVER_RUN_REWARD_COLUMNS)}")
        if args.figure:
            plot_error_over_run(pd.read_csv(args.csv))[0].figure.savefig(
                args.figure, dpi=80, metadata={"Software": None}, bbox_inches="tight")
            print(f"figure written to {args.figure}")
        return 0
    if not args.plot_only:
        table = measure(args.env, checkpoints=tuple(args.updates))
        print(f"written to {write_csv(table, args.csv)}")
    if args.figure:
        observer_error_figure(pd.read_csv(args.csv)).savefig(
            args.figure, dpi=80, metadata={"Software": None})
        print(f"figure written to {args.figure}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
