"""What a trained video D would pay for the video of *another* policy.

A learned reward teaches only if it ranks behaviours the learner has not shown yet above
what it does now. A run's D is trained against the learner's own rollouts, so its
accuracy on them (``disc_acc_imitator``) says nothing about that ranking. The probe asks
it directly: film other policies (the expert on episodes D never saw, a policy trained on
the task's reward, an oracle's walker), and sum what the run's final D pays along each
episode::

    R_D(episode) = sum_{t=0}^{T-1} r(x_t),   x_t = the stack ending at o_{t+1}
    r(x) = -log D(x) = softplus(-logit(x))    the paper's reward (D = P(imitator | x))
    r(x) = -logit(x)                          under reward_form="logit"

with the run's own stack stride (``envs.frame_stacks``). Read the table two ways:

- the expert's held-out episodes against the demos': D paying both alike means it learned
  the expert's motion, not its ten recordings (a D that memorised the demos would call
  new expert episodes "imitator");
- a walker that is not the expert against the learner's own episodes: if D pays it far
  more, the reward already ranks walking above what the learner does, and the learner has
  not found it (an optimisation problem); if not, the reward itself does not point to
  the expert.

Over training (:func:`probe_over_training`): a run keeps D's weights at each learning-curve
point beside the policy it evaluated there, so D_N can be shown the expert and the learner
of the same point N: the reward's gap between them as the learner then was.

Pitfall: D is trained on two classes only (the demos and the learner's latest rollouts).
A film far from both gets whatever the network extrapolates; "called expert" is D's
verdict (logit < 0), not a measure of likeness, and a final D says nothing about the
rewards earlier in the run (the D's kept at the curve points do).

Usage::

    from ifo_kit import load_expert, record_demos
    from ifo_kit.research.reward_probe import load_run_discriminator, probe_rewards

    ENV = "Walker2d-v5"
    d = load_run_discriminator("runs/walker_1m_s0")
    films = {"expert, new episodes": record_demos(load_expert(ENV), ENV, 3, seed=700_000),
             "the run's own policy": record_demos(load_expert("runs/walker_1m_s0/policy"),
                                                  ENV, 3, seed=700_000)}
    probe_rewards(d, films)       # a DataFrame, one row per film

    from ifo_kit.research.reward_probe import over_training_summary, probe_over_training
    over_training_summary(probe_over_training("runs/walker_1m_s0"))   # a row a point
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ifo_kit.discriminator import DiscriminatorConfig, StackDiscriminator, reward_from_logits

#: the methods the probe reads: their reward model is the video D (``StackDiscriminator``)
#: of a ``DiscriminatorTrainer``, saved in ``reward_model.pt``, and their policy reads
#: the state, so ``record_demos`` can film it. GAIfO's D is a video D too, but its policy
#: reads frames, so its own episodes cannot be filmed that way.
VIDEO_D_METHODS = ("proprio", "proprio-sac")


@dataclass
class RunDiscriminator:
    """A run's final video D and what its stacks were made of.

    Attributes:
        model: D in eval mode, logits high for the imitator.
        env_id: the run's domain.
        stack_stride: control steps between a stack's frames (1 = the paper's).
        frames_per_step: frames rendered per control step (``render_substeps``).
        record: the run's ``result.json`` (empty for a D built by hand).
    """

    model: StackDiscriminator
    env_id: str
    stack_stride: int = 1
    frames_per_step: int = 1
    record: dict = field(default_factory=dict)


def kept_discriminators(run_dir: str | os.PathLike) -> list[tuple[int, Path]]:
    """(env steps, file) of each D a run kept at its learning curve's points
    (``RUN/curve_discriminators/step_N.pt``, ``methods.runner.save_curve_discriminator``),
    by steps; ``[]`` for a run that kept none (runs made before the kit kept them)."""
    from ifo_kit.methods.runner import CURVE_DISCRIMINATORS

    folder = Path(run_dir) / CURVE_DISCRIMINATORS
    return sorted((int(f.stem.split("_")[1]), f) for f in folder.glob("step_*.pt"))


def _run_record(run_dir: Path) -> dict:
    """``result.json`` of a finished run; for one still running (or interrupted), the
    parts of a record the probe reads, from its checkpoint's config."""
    from ifo_kit.methods.runner import CHECKPOINT
    from ifo_kit.runs import load_checkpoint

    if (run_dir / "result.json").exists():
        return json.loads((run_dir / "result.json").read_text())
    if not (run_dir / CHECKPOINT).exists():
        raise FileNotFoundError(f"{run_dir} has no result.json or {CHECKPOINT}: not a run "
                                "folder (train --out)")
    config = load_checkpoint(run_dir / CHECKPOINT, required=("config",))["config"]
    return {"env_id": config["env_id"], "method": config["method"], "seed": config["seed"],
            "control": config.get("control"), "config": config}


def load_run_discriminator(run_dir: str | os.PathLike, step: int | None = None
                           ) -> RunDiscriminator:
    """A run folder's D: the final one (``reward_model.pt``, ``step=None``) or the one it
    kept at the curve point of ``step`` env steps (:func:`kept_discriminators`), which a
    run still in progress can be asked for too.

    Raises:
        FileNotFoundError: the final D of a run that has not finished, or a ``step`` with
            no kept D (the message lists the kept steps).
        ValueError: the run is not of :data:`VIDEO_D_METHODS` (GAIfO, BCO, TCN, a state
            discriminator) or is a control that trains no D.
    """
    from ifo_kit.runs import CONTROLS_WITHOUT_D

    run_dir = Path(run_dir)
    if step is None:
        missing = [name for name in ("result.json", "reward_model.pt")
                   if not (run_dir / name).exists()]
        if missing:
            raise FileNotFoundError(f"{run_dir} has no {' or '.join(missing)}: only a "
                                    "finished run folder holds its final D")
        weights = run_dir / "reward_model.pt"
    else:
        kept = dict(kept_discriminators(run_dir))
        if step not in kept:
            raise FileNotFoundError(
                f"{run_dir} kept no D at {step} env steps; it kept D at "
                f"{', '.join(map(str, kept)) or 'no curve point'}")
        weights = kept[step]
    record = _run_record(run_dir)
    config = record["config"]
    if record["method"] not in VIDEO_D_METHODS or config.get("control") in CONTROLS_WITHOUT_D:
        what = config.get("control") or record["method"]
        raise ValueError(f"{run_dir} ({what}) has no video discriminator the probe can "
                         f"read; it reads the D of {', '.join(VIDEO_D_METHODS)} runs")
    disc = DiscriminatorConfig.from_saved(config["disc"])
    return RunDiscriminator(_load_weights(disc, weights),
                            record["env_id"],
                            stack_stride=int(config.get("stack_stride") or 1),
                            frames_per_step=int(config.get("render_substeps") or 1),
                            record=record)


def _load_weights(config: DiscriminatorConfig, weights: Path) -> StackDiscriminator:
    """A D of ``config`` with the ``{"model": ...}`` weights saved in ``weights``."""
    from ifo_kit.runs import load_checkpoint

    model = StackDiscriminator(config)
    model.load_state_dict(load_checkpoint(weights, required=("model",))["model"])
    return model.eval()


def episode_logits(d: RunDiscriminator, video: np.ndarray) -> np.ndarray:
    """D's logit at every control step of one episode's video.

    Args:
        d: the discriminator and its stacking.
        video: (k T + 1, 64, 64) uint8 frames o_0 .. o_{kT}, k = ``d.frames_per_step``.

    Returns:
        (T,) float64; entry t scores the stack that ends at control step t's last frame,
        the stack the learner's env hands D for that step.
    """
    from ifo_kit.demos import VideoDemos

    stacks = VideoDemos(d.env_id, [np.asarray(video)], frames_per_step=d.frames_per_step
                        ).stacks(d.stack_stride)
    return d.model.logits(stacks).numpy().astype(np.float64)


def episode_rewards(d: RunDiscriminator, video: np.ndarray) -> np.ndarray:
    """(T,) float64: the reward D pays at each control step of ``video``, in D's
    ``reward_form`` (``-log D`` > 0 for the paper's, ``-logit`` either sign), before the
    kit's return scaling (``rewards.ReturnScaler``)."""
    return _rewards(d, episode_logits(d, video))


def _rewards(d: RunDiscriminator, logits: np.ndarray) -> np.ndarray:
    import torch

    return reward_from_logits(torch.from_numpy(logits), d.model.config.reward_form).numpy()


def probe_rewards(d: RunDiscriminator, films: Mapping[str, object]):
    """What ``d`` pays each film, one row per film.

    Args:
        d: ``load_run_discriminator``'s result.
        films: name -> a ``DemoSet`` (``record_demos`` of any policy: its true returns
            give ``score``) or ``VideoDemos`` (``score`` NaN), of ``d.env_id``, filmed
            with ``d.frames_per_step`` frames per control step.

    Returns:
        pandas DataFrame indexed by film: ``episodes``; ``length`` (mean control steps);
        ``learned_return`` (mean over episodes of R_D) and ``learned_return_se`` (its
        standard error); ``reward_per_step`` (R_D / T, averaged over episodes);
        ``called_expert`` (share of steps with logit < 0, averaged over episodes);
        ``score`` (mean normalised true return).

    Raises:
        ValueError: a film of another domain, or filmed with another number of frames
            per control step than D was trained on.
    """
    import pandas as pd

    from ifo_kit.evaluation import normalized_score

    rows = {}
    for name, film in films.items():
        if film.env_id != d.env_id:
            raise ValueError(f"film {name!r} is of {film.env_id}, D of {d.env_id}")
        if film.frames_per_step != d.frames_per_step:
            raise ValueError(f"film {name!r} has {film.frames_per_step} frames per control "
                             f"step; D was trained on {d.frames_per_step}")
        returns, per_step, expert_share, lengths = [], [], [], []
        for video in film.videos:
            logits = episode_logits(d, video)
            rewards = _rewards(d, logits)
            returns.append(rewards.sum())
            per_step.append(rewards.mean())
            expert_share.append((logits < 0).mean())
            lengths.append(len(rewards))
        true = getattr(film, "returns", None)
        rows[name] = {
            "episodes": len(returns),
            "length": float(np.mean(lengths)),
            "learned_return": float(np.mean(returns)),
            "learned_return_se": (float(np.std(returns, ddof=1) / np.sqrt(len(returns)))
                                  if len(returns) > 1 else float("nan")),
            "reward_per_step": float(np.mean(per_step)),
            "called_expert": float(np.mean(expert_share)),
            "score": (float(np.mean(normalized_score(d.env_id, np.asarray(true))))
                      if true is not None else float("nan")),
        }
    return pd.DataFrame.from_dict(rows, orient="index")


#: film episode i is reset with FILM_SEED + i: far from the demos' (``train --demo-seed``,
#: 100000) and the evaluations' seeds, so "new episodes" are new
FILM_SEED = 700_000


#: the film of the shipped expert on new resets, in every probe
EXPERT_FILM = "the expert, new episodes"


def _policy_of(source: str):
    """A policy folder, a run folder (its ``policy/``) or an env id (its shipped expert)."""
    from ifo_kit.experts import load_expert

    path = Path(source)
    if (path / "result.json").exists():
        path = path / "policy"
    return load_expert(path if path.exists() else source)


def probe_runs(run_dirs, films: Mapping[str, str] | None = None, episodes: int = 3,
               seed: int = FILM_SEED, demo_seed: int = 100_000, progress: bool = True):
    """``probe_rewards`` for several finished runs of one domain, over the same films.

    Every run is shown: the shipped expert on new episodes (``seed``), the shipped expert
    on its demos' own resets (``demo_seed``: the first ``episodes`` of the demos D was
    trained on, when the run used ``train``'s default demos), the run's own final policy,
    and each of ``films``.

    Args:
        run_dirs: finished run folders (``load_run_discriminator``).
        films: name -> a policy folder, a run folder (its ``policy/``) or an env id (its
            shipped expert).
        episodes: episodes filmed of each policy.
        progress: a progress bar over the films.

    Returns:
        pandas DataFrame, one row per (run, film): ``run`` (the folder's name),
        ``env_id``, ``variant`` (``results.variant_of``: what the run changed), ``seed``,
        ``film`` and ``probe_rewards``'s columns.

    Raises:
        ValueError: runs of different domains or frame rates.
    """
    import pandas as pd
    from tqdm.auto import tqdm

    from ifo_kit.demos import record_demos
    from ifo_kit.experts import load_expert
    from ifo_kit.results import variant_of

    discs = {Path(r): load_run_discriminator(r) for r in run_dirs}
    kinds = {(d.env_id, d.frames_per_step) for d in discs.values()}
    if len(kinds) != 1:
        raise ValueError(f"the runs must share one domain and frame rate to share films, "
                         f"got {sorted(kinds)}")
    env_id, frames_per_step = kinds.pop()

    def film(policy, at: int):
        return record_demos(policy, env_id, episodes, seed=at, progress=False,
                            render_substeps=frames_per_step)

    expert = load_expert(env_id)
    shared = {EXPERT_FILM: (expert, seed),
              "the expert, its demos' resets": (expert, demo_seed)}
    shared.update({name: (_policy_of(src), seed) for name, src in (films or {}).items()})
    jobs = len(shared) + len(discs)
    bar = tqdm(total=jobs, desc=f"filming {env_id}", disable=not progress)
    recorded = {}
    for name, (policy, at) in shared.items():
        recorded[name] = film(policy, at)
        bar.update()
    tables = []
    for run_dir, d in discs.items():
        own = film(_policy_of(str(run_dir)), seed)
        bar.update()
        table = probe_rewards(d, {**recorded, "the run's own policy": own})
        tables.append(table.rename_axis("film").reset_index().assign(
            run=run_dir.name, env_id=env_id, variant=variant_of(d.record),
            seed=d.record.get("seed")))
    bar.close()
    columns = ["run", "env_id", "variant", "seed", "film"]
    long = pd.concat(tables, ignore_index=True)
    return long[columns + [c for c in long.columns if c not in columns]]


#: the film of the policy a run kept at the same curve point as the D that pays it
LEARNER_FILM = "the learner at that point"


def probe_over_training(run_dir: str | os.PathLike, films: Mapping[str, str] | None = None,
                        episodes: int = 3, seed: int = FILM_SEED, progress: bool = True,
                        every_policy: bool = False, final_d: bool = False):
    """What each D a run kept pays, over its training: at every curve point N with a kept
    D and a kept policy, D_N is shown the expert on new episodes (filmed once), the
    learner's own policy at N (``curve_policies/step_N``) and each of ``films``.

    The ratio of what D_N pays the expert to what it pays the learner at N is the reward's
    gap between them as the learner was then; a D that pays every film but the expert
    almost nothing has no slope where the learner is. Works on a run still in progress
    (its points so far).

    Args:
        run_dir: a run folder of :data:`VIDEO_D_METHODS` that kept its D's
            (:func:`kept_discriminators`).
        films: name -> a policy folder, a run folder or an env id, as in :func:`probe_runs`.
        episodes: episodes filmed of each policy, on resets ``seed + i``.
        every_policy: show every D_N the learner of *every* point k too (films "the
            learner at k"), so one can ask whether D_N ranks the run's own policies by
            how well they do (:func:`ranking_over_training`); each policy is filmed once.
        final_d: show only the run's final D (``reward_model.pt``), as the D of the last
            kept point, every kept policy (implies ``every_policy``): the ranking of a
            finished run that kept no D's (runs made before the kit kept them).

    Returns:
        pandas DataFrame, one row per (point, film): ``run`` (the folder's name),
        ``env_id``, ``variant``, ``seed`` (as :func:`probe_runs`), ``env_steps`` (D's
        point), ``film``, ``film_steps`` (the point of a learner's film; NA for the
        others) and :func:`probe_rewards`'s columns; :func:`over_training_summary` reads
        it.

    Raises:
        FileNotFoundError: the run kept no D at a point that has a kept policy.
    """
    import pandas as pd
    from tqdm.auto import tqdm

    from ifo_kit.research.curve_policies import kept_policies
    from ifo_kit.demos import record_demos
    from ifo_kit.experts import load_expert
    from ifo_kit.results import variant_of

    run_dir = Path(run_dir)
    policies = dict(kept_policies(run_dir))
    if final_d:     # the final D, at the last kept point (the final policy's)
        points = [(max(policies), None)]
    else:
        points = [(steps, f) for steps, f in kept_discriminators(run_dir) if steps in policies]
    if not points:
        raise FileNotFoundError(f"{run_dir} kept no D beside a kept policy (runs keep "
                                "curve_discriminators/ since the kit does; for an older "
                                "run, final_d=True shows its final D every kept policy)")
    # the run's record and D's config once (a running run's come from its checkpoint,
    # replay and all); each later point only swaps the weights
    first = load_run_discriminator(run_dir, None if final_d else points[0][0])
    env_id, frames_per_step = first.env_id, first.frames_per_step

    def film(policy):
        return record_demos(policy, env_id, episodes, seed=seed, progress=False,
                            render_substeps=frames_per_step)

    filmed = len(policies) if final_d else len(points)
    bar = tqdm(total=1 + len(films or {}) + filmed, desc=f"probing {run_dir.name}",
               disable=not progress)
    shared = {}
    for name, policy in {EXPERT_FILM: load_expert(env_id),
                         **{n: _policy_of(src) for n, src in (films or {}).items()}}.items():
        shared[name] = film(policy)
        bar.update()
    learners = {}   # kept policy's steps -> its film, each filmed once

    def learner_film(steps: int):
        if steps not in learners:
            learners[steps] = film(load_expert(policies[steps]))
            bar.update()
        return learners[steps]

    tables = []
    for steps, weights in points:
        d = first if final_d or steps == points[0][0] else replace(
            first, model=_load_weights(first.model.config, weights))
        if final_d:
            shown = sorted(policies)
        else:
            shown = [k for k, _ in points] if every_policy else [steps]
        names = {k: LEARNER_FILM if k == steps else f"the learner at {k}" for k in shown}
        table = probe_rewards(d, {**shared, **{names[k]: learner_film(k) for k in shown}})
        film_steps = {name: k for k, name in names.items()}
        tables.append(table.rename_axis("film").reset_index().assign(
            env_steps=steps, film_steps=lambda t: t["film"].map(film_steps).astype("Int64")))
    bar.close()
    columns = ["run", "env_id", "variant", "seed", "env_steps", "film", "film_steps"]
    long = pd.concat(tables, ignore_index=True).assign(
        run=run_dir.name, env_id=env_id, variant=variant_of(first.record),
        seed=first.record.get("seed"))
    return long[columns + [c for c in long.columns if c not in columns]]


def over_training_summary(table):
    """:func:`probe_over_training`'s rows (of one run or several) as one row per run and
    point: ``run``, ``seed``, ``env_steps``, ``learner_score`` (the learner's normalised
    score on the filmed episodes), ``learner_reward`` and ``expert_reward`` (D's reward
    per step for each), ``expert_minus_learner`` and ``expert_over_learner`` (the ratio
    means something only under the paper's -log D, where both are > 0), by run and
    steps."""
    import pandas as pd

    keys = ["run", "seed", "env_steps"]

    def film(name):
        return table[table["film"] == name].set_index(keys)

    learner, expert = film(LEARNER_FILM), film(EXPERT_FILM)
    return pd.DataFrame({
        "learner_score": learner["score"],
        "learner_reward": learner["reward_per_step"],
        "expert_reward": expert["reward_per_step"],
        "expert_minus_learner": expert["reward_per_step"] - learner["reward_per_step"],
        "expert_over_learner": expert["reward_per_step"] / learner["reward_per_step"],
    }).sort_index().reset_index()


#: the kit's probe of its Walker2d runs at 1M env steps (``probe_runs`` of each arm's
#: seeds, written with ``python -m ifo_kit probe ... --csv``)
PROBE_TABLE = Path(__file__).resolve().parent.parent / "results" / "reward_probe.csv"

#: the film that differs per run
OWN_FILM = "the run's own policy"


def _median_range(values) -> str:
    values = np.asarray(values, dtype=float)
    if len(values) == 1:
        return f"{values[0]:.2f}"
    return f"{np.median(values):.2f} [{values.min():.2f}, {values.max():.2f}]"


def probe_markdown(table, arms: Mapping[str, str]) -> str:
    """``probe_runs`` rows of several runs as two Markdown tables, films down, arms
    across: the reward D pays per step, then the share of steps it calls expert; each
    cell the median over the arm's seeds with [min, max]. A last row gives the score of
    each arm's own policies.

    Args:
        table: rows with ``variant``, ``seed``, ``film``, ``score``, ``reward_per_step``
            and ``called_expert``.
        arms: display name -> variant, in column order; arms without rows are left out.
    """
    present = {name: v for name, v in arms.items() if (table["variant"] == v).any()}
    films = list(dict.fromkeys(table["film"]))

    def seeds(variant):
        return ",".join(str(s) for s in sorted(set(table.loc[table["variant"] == variant,
                                                             "seed"])))

    header = " | ".join(f"{name} (seeds {seeds(v)})" for name, v in present.items())
    blocks = []
    for column, title in (("reward_per_step", "D's reward per step (-log D, before scaling)"),
                          ("called_expert", "share of steps D calls expert")):
        lines = [f"| film | its score | {header} |",
                 "|---|---:|" + "---:|" * len(present)]
        for film in films:
            rows = table[table["film"] == film]
            score = "each run's, below" if film == OWN_FILM else f"{rows['score'].median():.3f}"
            cells = [_median_range(rows.loc[rows["variant"] == v, column])
                     for v in present.values()]
            lines.append(f"| {film} | {score} | " + " | ".join(cells) + " |")
        if column == "reward_per_step":
            own = table[table["film"] == OWN_FILM]
            lines.append("| (the run's own policy: its score) | | " + " | ".join(
                _median_range(own.loc[own["variant"] == v, "score"])
                for v in present.values()) + " |")
        blocks.append(f"{title}:\n\n" + "\n".join(lines))
    return "\n\n".join(blocks) + "\n"


#: the kit's probe over training of its Walker2d runs that kept their D's
#: (``probe_over_training`` of each, written with ``python -m ifo_kit probe RUN
#: --over-training --every-policy --csv``, the runs' rows one after another; several
#: arms, so read one with ``load_over_training(variant=...)``)
OVER_TRAINING_TABLE = (Path(__file__).resolve().parent.parent / "results"
                       / "reward_probe_over_training.csv")


def load_over_training(path: str | os.PathLike = OVER_TRAINING_TABLE,
                       variant: str | None = None):
    """A :func:`probe_over_training` table written to CSV, as it was: ``variant`` ""
    (the method's defaults) kept a string, ``film_steps`` an integer column with NA for
    the films that are not the learner's. With ``variant``, only that arm's rows (the
    table's summaries pool every run they are given).

    Raises:
        ValueError: no row of ``variant``; the message lists the table's variants.
    """
    import pandas as pd

    table = pd.read_csv(path, keep_default_na=False)
    if variant is not None:
        if not (table["variant"] == variant).any():
            raise ValueError(f"no run of variant {variant!r} in {path} (its variants: "
                             f"{sorted(set(table['variant']))})")
        table = table[table["variant"] == variant].reset_index(drop=True)
    steps = pd.to_numeric(table["film_steps"].replace("", None), errors="raise")
    return table.assign(film_steps=steps.astype("Int64"))


#: the columns of :func:`over_training_markdown`, with their headers
OVER_TRAINING_COLUMNS = {
    "learner_score": "the learner's score",
    "learner_reward": "D's reward per step: the learner",
    "expert_reward": "D's reward per step: the expert",
    "expert_over_learner": "expert / learner",
}


def ranking_over_training(table, n_permutations: int = 2_000):
    """Does each kept D rank the run's own kept policies by how well they do? From
    :func:`probe_over_training` with ``every_policy=True``, one row per run and D's point:
    ``rho`` and ``p`` (Spearman's rank correlation of D_N's reward per step with the true
    score over the learner films, and its permutation p-value, ``results.rank_correlation``;
    NaN under three films or where all are paid or score alike),
    ``policies`` (how many), ``better`` (films that score above the learner of point N)
    and ``better_paid_more`` (the share of those that D_N pays more per step than it; NaN
    where none scores above).

    A D with a slope where the learner is pays the policies that do better more; a D that
    calls everything the learner has done "imitator" alike does not.

    Raises:
        ValueError: a table without learner films of other points (``every_policy=False``).
    """
    import pandas as pd

    from ifo_kit.results.uncertainty import rank_correlation

    learners = table[table["film_steps"].notna()]
    if (learners["film_steps"] == learners["env_steps"]).all():
        raise ValueError("ranking_over_training needs every D shown every kept policy: "
                         "probe_over_training(..., every_policy=True)")
    rows = []
    for (run, seed, steps), shown in learners.groupby(["run", "seed", "env_steps"], sort=True):
        own = shown[shown["film_steps"] == steps].iloc[0]
        better = shown[shown["score"] > own["score"]]
        try:
            rho, p = rank_correlation(shown["reward_per_step"], shown["score"], n_permutations)
        except ValueError:   # under 3 policies, or all paid (or scored) alike
            rho, p = float("nan"), float("nan")
        rows.append({"run": run, "seed": seed, "env_steps": steps, "rho": rho, "p": p,
                     "policies": len(shown), "better": len(better),
                     "better_paid_more": (float((better["reward_per_step"]
                                                 > own["reward_per_step"]).mean())
                                          if len(better) else float("nan"))})
    return pd.DataFrame(rows)


def over_training_markdown(summary, ranking=None) -> str:
    """:func:`over_training_summary` of several seeds of one arm as a Markdown table, one
    row per quarter of training: each column the median over seeds (with [min, max]) of
    each seed's mean over the quarter's points (``study.quarter_means``; a point at env
    steps in ((q-1)/4, q/4] of the run's last). With ``ranking``
    (:func:`ranking_over_training` of the same runs), a last column gives ``rho``
    likewise: how well D ranked the run's own policies by their score."""
    from ifo_kit.research.study import quarter_means

    columns = dict(OVER_TRAINING_COLUMNS)
    frame = summary
    if ranking is not None:
        frame = summary.merge(ranking[["run", "seed", "env_steps", "rho"]],
                              on=["run", "seed", "env_steps"], how="left")
        columns["rho"] = "D ranks the learner's policies (rho)"
    by_step = frame.assign(iteration=frame["env_steps"])
    quarters = {column: quarter_means(by_step, column) for column in columns}
    seeds = ",".join(str(s) for s in sorted(set(frame["seed"])))
    last = int(frame["env_steps"].max())
    lines = [f"| quarter of training (seeds {seeds}) | " + " | ".join(columns.values()) + " |",
             "|---|" + "---:|" * len(columns)]
    for q in (1, 2, 3, 4):
        span = f"{q} ({(q - 1) * last // 4 // 1000}k-{q * last // 4 // 1000}k)"
        cells = [_median_range(quarters[c][q].dropna()) for c in columns]
        lines.append(f"| {span} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


#: the final D of each Walker2d 1M run that kept its policies, shown every kept policy
#: (``python -m ifo_kit probe RUN --over-training --final-d --csv``; for a run that kept
#: its D's, the same rows are its ``--every-policy`` table's last point), one run after
#: another
FINAL_RANKING_TABLE = (Path(__file__).resolve().parent.parent / "results"
                       / "reward_probe_final_ranking.csv")


def final_ranking(table, runs):
    """How well each run's final D ranks the run's own kept policies, beside the run's
    evaluated score: one row per run of ``table`` (:func:`probe_over_training` rows with
    ``final_d=True`` of several runs) with ``run``, ``variant``, ``seed``, ``rho``, ``p``,
    ``policies`` (as :func:`ranking_over_training`) and ``score`` (the run's
    ``normalized_score`` in ``runs``, matched on variant and seed: the evaluation over
    many episodes, not the probe's films).

    Raises:
        ValueError: ``table`` has more than one D per run, or a run has no row in ``runs``
            (or more than one).
    """
    import pandas as pd

    points = table.groupby("run")["env_steps"].nunique()
    if (points > 1).any():
        raise ValueError(f"final_ranking wants each run's final D alone; "
                         f"{list(points[points > 1].index)} have several "
                         "(probe_over_training(..., final_d=True))")
    ranking = ranking_over_training(table)
    variants = table.drop_duplicates("run").set_index("run")["variant"]
    ranking = ranking.assign(variant=ranking["run"].map(variants))
    scores = runs.groupby(["variant", "seed"])["normalized_score"]
    counts, firsts = scores.size(), scores.first()
    rows = []
    for _, row in ranking.iterrows():
        key = (row["variant"], row["seed"])
        if counts.get(key, 0) != 1:
            raise ValueError(f"run {row['run']} {key} has {counts.get(key, 0)} rows in runs; "
                             "wants exactly one")
        rows.append({**row[["run", "variant", "seed", "rho", "p", "policies"]].to_dict(),
                     "score": float(firsts[key])})
    return pd.DataFrame(rows)


def final_ranking_markdown(ranking, arms: Mapping[str, str], n_permutations: int = 10_000
                           ) -> str:
    """:func:`final_ranking` as a Markdown table, one row per arm (display name ->
    variant, in order; arms without runs are left out): the final D's rho over the run's
    kept policies and the run's score, seed by seed, then a line with Spearman's rho of
    the two over the runs shown (of ``arms``, with a rho) and its permutation p-value
    (``results.rank_correlation``).

    Pitfall: the cause can run either way; a run that learned leaves kept policies that
    differ more, which are easier to rank."""
    from ifo_kit.results.uncertainty import rank_correlation

    shown = ranking[ranking["variant"].isin(list(arms.values()))].dropna(subset=["rho"])
    lines = ["| arm (seeds) | the final D's rho over the run's kept policies | the run's score |",
             "|---|---|---|"]
    for name, variant in arms.items():
        rows = shown[shown["variant"] == variant].sort_values("seed")
        if rows.empty:
            continue
        seeds = ",".join(str(s) for s in rows["seed"])
        rho = ", ".join(f"{r:.2f}" for r in rows["rho"])
        score = ", ".join(f"{s:.3f}" for s in rows["score"])
        lines.append(f"| {name} ({seeds}) | {rho} | {score} |")
    rho, p = rank_correlation(shown["rho"], shown["score"], n_permutations)
    p_text = "< 0.001" if p < 0.001 else f"= {p:.3f}"
    return ("\n".join(lines) + f"\n\nOver the {len(shown)} runs, the final D's rho and the "
            f"run's score: Spearman {rho:.2f} (permutation p {p_text}, "
            f"{n_permutations:,} permutations).\n")
