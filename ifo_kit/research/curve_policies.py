"""A run's learning curve evaluated again: did the run give back what it reached, or was
its peak a lucky short evaluation?

During training the learning curve evaluates the policy over only a few episodes (3 at the
full profile) every ~5% of the budget. Its highest point is then the largest of ~20 noisy
numbers, biased upward, and a fall from it to the final score may be noise, not
forgetting. The method's runs keep the policy of every curve point
(``RUN/curve_policies/step_N/``, ``methods.runner.curve_policy_saver``; ``proprio-sac``'s
too); this module
evaluates each of them again over many fresh episodes.

The peak is *chosen* on the short evaluations and *scored* on the new ones, so its score
carries no selection bias (choosing the best of the new evaluations would bring the bias
back). Every kept policy is evaluated on the same reset seeds (common random numbers), so
the differences between points are less noisy than the points.

Pitfall: the true reward is used here only to diagnose a run. Picking the best kept policy
by its true return and calling that the imitator would use the task reward, which an
agent that learns from video does not have.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from ifo_kit.methods.runner import CHECKPOINT, CURVE_POLICIES
from ifo_kit.results.curves import peak_against_final  # noqa: F401  (public here too)

#: the reset seed of a re-evaluation: episode i of every kept policy is reset with
#: ``REEVALUATION_SEED + i`` (training uses the run's seed, curve points 500_000 + its
#: iteration, the final evaluation ``evaluation.FINAL_EVAL_SEED``)
REEVALUATION_SEED = 700_000

#: the columns of :func:`reevaluate_curve`
COLUMNS = ("env_steps", "point", "score", "score_stderr", "terminated_fraction",
           "episodes")
#: what names a run in a table of several runs' re-evaluations (``steps``: its budget;
#: ``control``: "" for the method, else the control's name)
RUN_COLUMNS = ("env_id", "method", "control", "variant", "seed", "steps")
#: the re-evaluations shipped with the kit (``load_reevaluations``), one row per kept policy
REEVALUATION_TABLE = Path(__file__).parent.parent / "results" / "curve_reevaluation.csv"
#: the same for the off-policy route's runs (``results/proprio_sac.csv``); its 300k
#: HalfCheetah runs kept their policies from the 110k point on (their first 100k env steps
#: were trained before ``proprio-sac`` kept them)
SAC_REEVALUATION_TABLE = Path(__file__).parent.parent / "results" / "curve_reevaluation_sac.csv"


def kept_policies(run_dir: str | Path) -> list[tuple[int, Path]]:
    """(env steps, policy folder) of every policy the run kept, by env steps.

    Raises:
        FileNotFoundError: the folder kept none (a run made before the kit kept them, a
            pixel policy's run, or not a run folder).
    """
    folder = Path(run_dir) / CURVE_POLICIES
    kept = sorted((int(path.name.removeprefix("step_")), path)
                  for path in folder.glob("step_*") if (path / "policy.zip").exists())
    if not kept:
        raise FileNotFoundError(
            f"{folder} holds no kept policies: only runs of a state policy made by this "
            "version of the kit keep one per learning-curve point")
    return kept


def recorded_curve(run_dir: str | Path) -> list[dict]:
    """The run's learning curve: ``result.json``'s, else (a run still going or stopped)
    its checkpoint's."""
    run_dir = Path(run_dir)
    if (run_dir / "result.json").exists():
        return json.loads((run_dir / "result.json").read_text())["learning_curve"]
    if (run_dir / CHECKPOINT).exists():
        from ifo_kit.runs import load_checkpoint

        return load_checkpoint(run_dir / CHECKPOINT, required=("curve",))["curve"]
    return []


def reevaluate_curve(run_dir: str | Path, episodes: int = 20, seed: int = REEVALUATION_SEED,
                     progress: bool = True) -> pd.DataFrame:
    """Evaluate every kept policy of a run over ``episodes`` fresh episodes.

    Args:
        run_dir: a run folder (``train --out``).
        episodes: deterministic episodes per kept policy (the same reset seeds for all).
        seed: episode i is reset with ``seed + i``.
        progress: a progress bar over the kept policies.

    Returns:
        One row per kept policy with ``COLUMNS``: ``env_steps``; ``point``, the
        normalised return the learning curve recorded for it during training (NaN if
        the curve has no point at those steps); ``score`` ± ``score_stderr``, the
        normalised score over the new episodes (SE over episodes); the share of them the
        env ended before the time limit; ``episodes``.
    """
    from tqdm.auto import tqdm

    from ifo_kit.evaluation import episode_summary, evaluate
    from ifo_kit.experts import load_expert

    if episodes < 2:
        raise ValueError(f"episodes must be >= 2 to give a standard error, got {episodes}")
    points = {int(point["env_steps"]): point["normalized_return"]
              for point in recorded_curve(run_dir)}
    rows = []
    for steps, folder in tqdm(kept_policies(run_dir), desc="kept policies",
                              disable=not progress):
        policy = load_expert(folder)
        env_id = policy.meta["env_id"]
        result = evaluate(policy, env_id, episodes, seed=seed)
        summary = episode_summary(result, env_id)   # the score and its SE, as evaluate prints
        point = points.get(steps)
        rows.append({"env_steps": steps, "point": np.nan if point is None else float(point),
                     "score": summary["normalized_score"],
                     "score_stderr": summary["normalized_score_stderr"],
                     "terminated_fraction": result.terminated_fraction,
                     "episodes": episodes})
    return pd.DataFrame(rows, columns=list(COLUMNS))


#: the columns :func:`rescore_peaks` adds to a ``results.curve_peaks`` table
RESCORED_COLUMNS = ("peak_rescored", "peak_rescored_stderr", "last_rescored",
                    "last_rescored_stderr", "given_back_rescored",
                    "given_back_rescored_stderr", "given_back_decided")


def rescore_peaks(peaks: pd.DataFrame, reevaluations: pd.DataFrame) -> pd.DataFrame:
    """``results.curve_peaks``'s table with the gap from the peak measured again, on new
    episodes, for every run that was re-evaluated.

    ``given_back`` (peak - final) compares the largest of ~20 noisy 3-episode points with
    a 100-episode score, so it is biased towards "gave back". Here the peak is still
    *chosen* on the recorded points, but its policy and the last kept policy are both
    *scored* on the same new episodes (:func:`peak_against_final`).

    Args:
        peaks: ``results.curve_peaks`` rows (with ``RUN_COLUMNS``).
        reevaluations: :func:`load_reevaluations` rows, any runs.

    Returns:
        ``peaks`` with ``RESCORED_COLUMNS`` added: ``peak_rescored`` ± its SE (the recorded
        peak's policy over the new episodes), ``last_rescored`` ± its SE (the last kept
        policy), ``given_back_rescored`` = their difference ± its SE, and
        ``given_back_decided`` (more than 1.96 SE from zero, either sign: a negative
        value is a last policy decidedly better than the "peak"). NaN, and ``<NA>`` for
        ``given_back_decided``, where the run was not re-evaluated.

    Raises:
        ValueError: ``peaks`` lacks a column of ``RUN_COLUMNS``.
    """
    missing = [column for column in RUN_COLUMNS if column not in peaks.columns]
    if missing:
        raise ValueError(f"peaks lacks {missing}: pass results.curve_peaks' table")
    verdicts = {run: peak_against_final(table)
                for run, table in reevaluations.groupby(list(RUN_COLUMNS))}
    lines = []
    for _, line in peaks.iterrows():
        verdict = verdicts.get(tuple(line[column] for column in RUN_COLUMNS))
        if verdict is None:
            lines.append({column: np.nan for column in RESCORED_COLUMNS[:-1]}
                         | {"given_back_decided": pd.NA})
            continue
        lines.append({"peak_rescored": verdict["peak_score"],
                      "peak_rescored_stderr": verdict["peak_stderr"],
                      "last_rescored": verdict["final_score"],
                      "last_rescored_stderr": verdict["final_stderr"],
                      "given_back_rescored": verdict["given_back"],
                      "given_back_rescored_stderr": verdict["given_back_stderr"],
                      "given_back_decided": verdict["decided"]})
    added = pd.DataFrame(lines, index=peaks.index, columns=list(RESCORED_COLUMNS))
    return pd.concat([peaks, added.astype({"given_back_decided": "boolean"})], axis=1)


def median_curve(table: pd.DataFrame, column: str = "score") -> pd.Series:
    """The median over seeds of one arm's re-evaluated curves, point by point.

    Args:
        table: :func:`load_reevaluations` rows of one arm: one env, method, control,
            variant and budget, several seeds (select them first, e.g.
            ``table[table["variant"] == "disc_lr=0.0001"]``).
        column: ``"score"`` (the new episodes) or ``"point"`` (the recorded 3-episode
            points of the same policies).

    Returns:
        The median ``column`` at each ``env_steps`` (the index, ascending), over the seeds.

    Raises:
        ValueError: the rows hold more than one arm, or the seeds' kept policies are not
            at the same env steps (a median across different points would mix them).
    """
    arm = [column for column in RUN_COLUMNS if column != "seed"]
    if table.empty or len(table.drop_duplicates(arm)) != 1:
        raise ValueError(f"median_curve needs the rows of one arm (one {', '.join(arm)}); "
                         f"got {len(table.drop_duplicates(arm))}")
    scores = table.pivot(index="env_steps", columns="seed", values=column)
    if scores.isna().any().any():
        raise ValueError("the seeds' kept policies are at different env steps: "
                         f"{scores.columns[scores.isna().any()].tolist()} lack some")
    return scores.median(axis=1).rename(f"median_{column}")


def run_columns(run_dir: str | Path) -> dict:
    """``RUN_COLUMNS`` of a finished run, from its ``result.json`` (the variant as the
    results table names it, ``results.records.variant_of``)."""
    from ifo_kit.results.records import variant_of

    path = Path(run_dir) / "result.json"
    if not path.exists():
        raise FileNotFoundError(f"{path} does not exist: is the run finished?")
    record = json.loads(path.read_text())
    return {"env_id": record["env_id"], "method": record["method"],
            "control": record.get("control") or "", "variant": variant_of(record),
            "seed": int(record["seed"]),
            "steps": int(record["config"]["steps"])}


def add_reevaluation(run_dir: str | Path, table: pd.DataFrame,
                     path: str | Path = REEVALUATION_TABLE) -> pd.DataFrame:
    """Write ``table`` (:func:`reevaluate_curve` of ``run_dir``) into the table at
    ``path`` under the run's ``RUN_COLUMNS``, replacing an earlier re-evaluation of the
    same run; returns the whole table as written (atomically)."""
    from ifo_kit.runs import atomic_write

    new = table.assign(**run_columns(run_dir))[list(RUN_COLUMNS + COLUMNS)]
    path = Path(path)
    if path.exists():
        old = load_reevaluations(path)
        same_run = np.logical_and.reduce([old[c] == new[c].iloc[0] for c in RUN_COLUMNS])
        new = pd.concat([old[~same_run], new], ignore_index=True)
    atomic_write(path, lambda tmp: new.to_csv(tmp, index=False, float_format="%.6g"))
    return new


def load_reevaluations(path: str | Path = REEVALUATION_TABLE) -> pd.DataFrame:
    """The re-evaluations at ``path`` (``RUN_COLUMNS + COLUMNS``; ``variant`` "" for
    the method's defaults, ``control`` "" for the method itself)."""
    table = pd.read_csv(path, keep_default_na=False, na_values={"point": [""]})
    return table.astype({"seed": int, "steps": int, "env_steps": int, "episodes": int})
