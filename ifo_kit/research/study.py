"""The discriminator study: which option of D keeps its reward informative.

Each *arm* is the method with one change to D (``DiscriminatorConfig`` fields, set with
``python -m ifo_kit train --disc-option KEY=VALUE`` or ``--reward-form``), run on the same
domain, demos, budget and seeds. Its runs are rows of a results table (``variant`` names
the change from the domain's default D, so one arm's variant differs between domains:
:func:`arm_variants`) and each run's ``logs/progress.csv`` holds D's statistics per
iteration:

* ``acc_imitator``: the fraction of the latest rollout's stacks D called imitator while it
  trained on them. Near 1 for most of a run is the sign of a saturated D, whose reward
  no longer ranks the imitator's behaviours.
* ``reward_std``: the spread of the learned reward over the rollout (before scaling). PPO
  learns from differences of reward; a spread near 0 teaches nothing.

:func:`shipped_study` reads the kit's own study of one domain (Hopper; HalfCheetah),
:func:`collect_curves` gathers those per iteration, :func:`study_table` summarises each arm
(score mean and standard error over seeds, D's statistics over the last quarter of training).
:func:`substeps_study` reads the render-substeps lever's runs the same way,
:func:`full_budget_study` the method's levers on Walker2d at 1M (D curves where logs were kept), and
:func:`shipped_sac_curves` the off-policy runs (``--method proprio-sac``) of one D,
:func:`sac_levers_study` D's levers tried under them on one domain and budget, and
:func:`sac_oracle_study` the video D beside an oracle D over the expert's states
(``--method gaifo-state-sac``) under the same SAC.
:func:`run_statistics` puts every run's score beside its own D statistics, and
:func:`rank_correlation` asks whether a statistic predicts the score across runs (a
permutation test on Spearman's rank correlation).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ifo_kit.results.uncertainty import rank_correlation  # noqa: F401  (public here too)

#: arm -> its D, as ``DiscriminatorConfig`` fields over the paper's D, in display order;
#: the first arm is the one every other is compared with
ARMS = {
    "the paper's D": {},
    "random shift 4 px": {"random_shift": 4},
    "gradient penalty 10": {"gradient_penalty": 10.0},
    "spectral norm": {"spectral_norm": True},
    "D learning rate 1e-4": {"learning_rate": 1e-4},
    "gradient penalty + lr 1e-4": {"gradient_penalty": 10.0, "learning_rate": 1e-4},
    "reward -logit D": {"reward_form": "logit"},
    "random shift + -logit D": {"random_shift": 4, "reward_form": "logit"},
}


def arm_variants(env_id: str, arms: dict[str, dict] = ARMS) -> dict[str, str]:
    """arm -> the ``variant`` its rows carry on ``env_id`` (``results.variant_of``): the
    arm's departures from the method's default D *on that domain*. On Hopper the paper's
    D is the default (``""``); on HalfCheetah-v5 the default is random shift with
    ``-logit D``, so there that arm is ``""`` and the paper's D is
    ``"reward_form=neg_log_d;random_shift=0"``."""
    from dataclasses import asdict

    from ifo_kit.discriminator import DiscriminatorConfig
    from ifo_kit.results import variant_of

    return {arm: variant_of({"env_id": env_id, "method": "proprio",
                             "config": {"disc": asdict(DiscriminatorConfig(**options))}})
            for arm, options in arms.items()}


#: D's statistics per iteration of the shipped study's runs (:func:`collect_curves`)
STUDY_CURVES = Path(__file__).resolve().parent.parent / "results" / "discriminator_study_curves.csv"

#: per-iteration columns of ``progress.csv`` the study reads -> its own names
CURVE_COLUMNS = {"imitation/iteration": "iteration", "time/total_timesteps": "env_steps",
                 "disc/acc_expert": "acc_expert", "disc/acc_imitator": "acc_imitator",
                 "imitation/learned_reward_mean": "reward_mean",
                 "imitation/learned_reward_std": "reward_std"}


def shipped_study(env_id: str = "Hopper-v5", steps: int = 200_000
                  ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The kit's own study on one domain: its results rows (10 demos, ``steps`` env steps,
    status ok, the arms of :data:`ARMS` only, known by :func:`arm_variants`) and D's
    statistics per iteration of the same domain's runs (:data:`STUDY_CURVES`).

    Raises:
        ValueError: the shipped study has no rows for ``env_id`` at ``steps``.
    """
    from ifo_kit.results import STUDY_TABLE, load_results

    rows = _arm_rows(load_results(STUDY_TABLE), env_id, steps, arm_variants(env_id))
    if rows.empty:
        raise ValueError(f"the shipped discriminator study has no {env_id} rows at {steps} "
                         f"env steps")
    return _with_curves(rows, env_id)


def _with_curves(rows: pd.DataFrame, env_id: str) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``rows`` renumbered, with :data:`STUDY_CURVES`' rows of ``env_id``."""
    curves = pd.read_csv(STUDY_CURVES, keep_default_na=False)
    return rows.reset_index(drop=True), curves[curves["env_id"] == env_id]


#: the render-substeps lever (``--render-substeps 5``: a frame at each physics step of a
#: control step) on HalfCheetah, with and without the domain's random shift: arm -> its
#: rows' variant (HalfCheetah's default D is random shift 4 px with -logit D)
SUBSTEP_ARMS = {
    "the domain's D, 1 frame per control step": "",
    "the domain's D, 5 frames per control step": "render_substeps=5",
    "no random shift, 1 frame per control step": "random_shift=0",
    "no random shift, 5 frames per control step": "random_shift=0;render_substeps=5",
}


def substeps_study(env_id: str = "HalfCheetah-v5", steps: int = 200_000,
                   arms: dict[str, str] = SUBSTEP_ARMS) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The render-substeps lever's runs: the one-frame arms are the discriminator study's
    rows, the five-frame arms rows of ``results/full_budget.csv``, all at ``steps`` with
    10 demos; with :data:`STUDY_CURVES` (which holds both), for :func:`study_table`
    with ``arms``.

    Raises:
        ValueError: no render-substeps run of ``arms`` for ``env_id`` at ``steps``.
    """
    from ifo_kit.results import FULL_BUDGET_TABLE, STUDY_TABLE, load_results

    rows = _arm_rows(load_results(STUDY_TABLE, FULL_BUDGET_TABLE), env_id, steps, arms)
    if not rows["variant"].str.contains("render_substeps").any():
        raise ValueError(f"no render-substeps rows for {env_id} at {steps} env steps")
    return _with_curves(rows, env_id)


#: what D sees, how fast it learns and how smooth it is on Walker2d at the target's
#: budget (PPO, 1M env steps, the full-budget table): arm -> its rows' variant, the
#: paper's D first. Random shift and a stack stride change what D sees (a jittered image;
#: frames 4 control steps apart, ``--stack-stride 4``), the slower D how fast it learns,
#: the gradient penalty how steeply its logit may change between the two classes, and
#: the replay (with the penalty) which imitator stacks it learns from: half of each
#: batch from the five rollouts before the latest. The penalty with the replay won, and
#: is the method's default D on Walker2d-v5 (``DomainSpec.method_disc``), so its rows'
#: variant is ``""`` and the paper's D's rows name the two options they turn off. The
#: last arm adds the slower D (Hopper's lever at 1M) to the default, run after the switch.
WALKER_1M_ARMS = {
    "the paper's D": "gradient_penalty=0.0;replay_size=0",
    "D learning rate 1e-4": "disc_lr=0.0001;gradient_penalty=0.0;replay_size=0",
    "random shift 4 px": "gradient_penalty=0.0;random_shift=4;replay_size=0",
    "stack stride 4": "gradient_penalty=0.0;replay_size=0;stack_stride=4",
    "gradient penalty 10": "replay_size=0",
    "gradient penalty 10 + replay": "",
    "gradient penalty 10 + replay, D learning rate 1e-4": "disc_lr=0.0001",
}


#: D's statistics per iteration of the Walker2d 1M runs of :data:`WALKER_1M_ARMS` whose
#: logs were kept (random shift, stack stride, the gradient penalty with and without the
#: replay, the replay's slowed down, and the paper's D's seeds from 4 on; the slower D
#: alone's were not, and its table row shows "-" for D; the paper's D's row gives its D's
#: statistics over those seeds only)
WALKER_1M_CURVES = Path(__file__).resolve().parent.parent / "results" / "walker_1m_curves.csv"


def full_budget_study(env_id: str = "Walker2d-v5", steps: int = 1_000_000,
                      arms: dict[str, str] = WALKER_1M_ARMS
                      ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The method's (``proprio``, PPO) finished runs of ``arms`` on ``env_id`` at ``steps``
    with 10 demos, from ``results/full_budget.csv``, and D's statistics per iteration of
    those whose logs ship (:data:`WALKER_1M_CURVES`), for :func:`study_table` with
    ``arms`` (an arm with no run there is absent: the table says "not run").

    Raises:
        ValueError: no run of ``arms`` there.
    """
    from ifo_kit.results import FULL_BUDGET_TABLE, load_results

    rows = _arm_rows(load_results(FULL_BUDGET_TABLE), env_id, steps, arms)
    rows = rows[rows["method"] == "proprio"]   # the oracles' rows share the paper's variant
    if rows.empty:
        raise ValueError(f"no full-budget proprio run of these arms for {env_id} at {steps} "
                         "env steps")
    curves = pd.read_csv(WALKER_1M_CURVES, keep_default_na=False)
    return (rows.sort_values(["variant", "seed"]).reset_index(drop=True),
            curves[curves["env_id"] == env_id])


#: D's statistics per D update (one every 1,000 env steps) of the shipped off-policy runs
#: (``proprio-sac`` and its oracle ``gaifo-state-sac``), one curve per (env_id, method,
#: variant, seed): that run's longest stretch, of which its rows at shorter budgets (the
#: same run, trained on from a checkpoint) are prefixes
SAC_CURVES = Path(__file__).resolve().parent.parent / "results" / "proprio_sac_curves.csv"


def shipped_sac_curves(env_id: str, variant: str, steps: int | None = None,
                       method: str = "proprio-sac") -> tuple[pd.DataFrame, pd.DataFrame]:
    """The shipped off-policy runs of one domain, method and D: their results rows at one
    budget (one per seed, status ok, no control) and D's statistics per update of the same
    runs up to that budget (:data:`SAC_CURVES`, columns of :data:`CURVE_COLUMNS` with
    ``env_id``, ``method``, ``variant`` and ``seed``), for
    :func:`ifo_kit.plotting.plot_seed_d_curves`.

    Args:
        env_id: the domain, e.g. ``"HalfCheetah-v5"``.
        variant: the rows' ``variant``, e.g. ``"reward_form=logit;random_shift=4"``
            (``""``: SAC's default D, the paper's).
        steps: the budget in env steps, e.g. ``100_000``: the rows evaluated there and each
            curve cut at it (a run trained on past it is, up to it, the shorter run).
            ``None``: each run's longest budget, whole curves.
        method: ``"proprio-sac"`` (D over video) or ``"gaifo-state-sac"`` (its oracle, D
            over the expert's states).

    Raises:
        ValueError: no shipped curve for that domain, method and variant, or no row of
            them at ``steps``.
    """
    from ifo_kit.results import PROPRIO_SAC_TABLE, load_results

    curves = pd.read_csv(SAC_CURVES, keep_default_na=False)
    curves = curves[(curves["env_id"] == env_id) & (curves["method"] == method)
                    & (curves["variant"] == variant)]
    if curves.empty:
        raise ValueError(f"no shipped {method} curves for {env_id} with variant {variant!r}")
    rows = load_results(PROPRIO_SAC_TABLE)
    rows = rows[(rows["env_id"] == env_id) & (rows["variant"].fillna("") == variant)
                & (rows["method"] == method) & (rows["status"] == "ok")
                & (rows["control"] == "") & rows["seed"].isin(curves["seed"].unique())]
    if steps is None:
        chosen = rows.sort_values("steps").groupby("seed").tail(1)
    else:
        chosen = rows[rows["steps"] == steps]
        if chosen.empty:
            raise ValueError(f"no shipped {method} rows for {env_id} with variant "
                             f"{variant!r} at {steps} env steps")
        curves = curves[curves["env_steps"] <= steps]
    return chosen.sort_values("seed").reset_index(drop=True), curves.reset_index(drop=True)


#: D's levers tried under ``proprio-sac`` on Walker2d: arm -> its rows' variant, each
#: over HalfCheetah's D (random shift 4 px with -logit D, the first arm and reference),
#: in the order they were run
SAC_LEVER_ARMS = {
    "HalfCheetah's D": "reward_form=logit;random_shift=4",
    "+ gradient penalty 10": "reward_form=logit;gradient_penalty=10.0;random_shift=4",
    "+ slower D (lr 1e-4)": "reward_form=logit;disc_lr=0.0001;random_shift=4",
    "+ spectral norm": "reward_form=logit;spectral_norm=True;random_shift=4",
}


def sac_levers_study(env_id: str = "Walker2d-v5", steps: int = 100_000,
                     arms: dict[str, str] = SAC_LEVER_ARMS) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The shipped ``proprio-sac`` runs of ``arms`` on ``env_id`` at ``steps``: their results
    rows and D's curves up to ``steps`` (:func:`shipped_sac_curves` per arm), for
    :func:`study_table` with ``arms``. An arm with no shipped run at ``steps`` is left out
    of both (the table says "not run").

    Raises:
        ValueError: no arm has a shipped run there.
    """
    return _shipped_sac_arms(env_id, steps, [("proprio-sac", v) for v in arms.values()])


def _shipped_sac_arms(env_id: str, steps: int,
                      runs: list[tuple[str, str]]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """:func:`shipped_sac_curves` of each (method, variant) in ``runs`` at ``steps``, rows
    and curves each in one frame; a pair with no shipped run there is left out.

    Raises:
        ValueError: no pair has a shipped run there.
    """
    rows, curves = [], []
    for method, variant in runs:
        try:
            arm_rows, arm_curves = shipped_sac_curves(env_id, variant, steps=steps,
                                                      method=method)
        except ValueError:
            continue
        rows.append(arm_rows)
        curves.append(arm_curves)
    if not rows:
        methods = "/".join(dict.fromkeys(method for method, _ in runs))
        raise ValueError(f"no shipped {methods} run of these arms for {env_id} at {steps} "
                         "env steps")
    return pd.concat(rows, ignore_index=True), pd.concat(curves, ignore_index=True)


#: what D reads under SAC on Walker2d: arm -> (method, its rows' variant). All pay -logit;
#: the video D is HalfCheetah's (random shift 4 px), the state D an MLP over the expert's
#: (s_t, s_{t+1}) (an oracle: a video never gives the states), alone and with DAC's
#: gradient penalty. Their variants differ, so :func:`study_table` tells the arms apart by
#: variant alone.
SAC_ORACLE_ARMS = {
    "D over video (HalfCheetah's)": ("proprio-sac", "reward_form=logit;random_shift=4"),
    "D over states (oracle)": ("gaifo-state-sac", "reward_form=logit"),
    "D over states + gradient penalty 10": ("gaifo-state-sac",
                                            "reward_form=logit;gradient_penalty=10.0"),
}


def sac_oracle_study(env_id: str = "Walker2d-v5", steps: int = 100_000,
                     arms: dict[str, tuple[str, str]] = SAC_ORACLE_ARMS
                     ) -> tuple[pd.DataFrame, pd.DataFrame, dict[str, str]]:
    """The shipped SAC runs whose D reads video against those whose D reads the expert's
    states, on ``env_id`` at ``steps``: their results rows, D's curves up to ``steps``
    (:func:`shipped_sac_curves` per arm) and the arms as :func:`study_table` takes them
    (arm -> variant). An arm with no shipped run there is left out of the rows and curves
    (the table says "not run").

    Raises:
        ValueError: two arms share a variant (the table could not tell them apart), or no
            arm has a shipped run there.
    """
    variants = [variant for _, variant in arms.values()]
    if len(set(variants)) != len(variants):
        raise ValueError(f"the arms' variants must differ, got {variants}")
    rows, curves = _shipped_sac_arms(env_id, steps, list(arms.values()))
    return rows, curves, {arm: variant for arm, (_, variant) in arms.items()}


def _arm_rows(rows: pd.DataFrame, env_id: str, steps: int, arms: dict[str, str]) -> pd.DataFrame:
    """The finished method rows of ``env_id`` at ``steps`` with 10 demos whose variant is
    one of ``arms``' (no controls, no stale rows)."""
    return rows[(rows["env_id"] == env_id) & (rows["steps"] == steps) & (rows["n_demos"] == 10)
                & (rows["control"] == "") & (rows["status"] == "ok")
                & ~rows["stale"].astype(bool) & rows["variant"].isin(list(arms.values()))]


def read_curve(run_dir: str | Path) -> pd.DataFrame:
    """One run's D statistics per iteration (columns of :data:`CURVE_COLUMNS`' values);
    ``reward_std`` is NaN for logs written before the kit logged it."""
    log = pd.read_csv(Path(run_dir) / "logs" / "progress.csv")
    missing = [c for c in CURVE_COLUMNS if c not in log and c != "imitation/learned_reward_std"]
    if missing:
        raise ValueError(f"{run_dir}: progress.csv has no column(s) {missing}")
    curve = log.reindex(columns=list(CURVE_COLUMNS)).rename(columns=CURVE_COLUMNS)
    return curve.dropna(subset=["iteration"]).astype(float)


def collect_curves(runs: dict[tuple[str, int], str | Path]) -> pd.DataFrame:
    """``{(variant, seed): run_dir}`` -> one tidy frame with ``variant`` and ``seed``."""
    frames = [read_curve(path).assign(variant=variant, seed=seed)
              for (variant, seed), path in runs.items()]
    return pd.concat(frames, ignore_index=True)


def _quarter(curves: pd.DataFrame, keys: list[str]) -> pd.Series:
    """Which quarter (1-4) of its run's D updates each row falls in, a run being a group
    of ``keys``: quarter q holds iterations in ((q-1)/4, q/4] of the run's last."""
    last = curves.groupby(keys)["iteration"].transform("max")
    return np.ceil(4 * curves["iteration"] / last).clip(1, 4).astype(int)


def last_quarter(curves: pd.DataFrame) -> pd.DataFrame:
    """Per (variant, seed): the mean of D's statistics over the last quarter of iterations."""
    keys = ["variant", "seed"]
    tail = curves[_quarter(curves, keys) == 4]
    return tail.groupby(keys)[["acc_expert", "acc_imitator", "reward_std"]].mean().reset_index()


def quarter_means(curves: pd.DataFrame, column: str = "acc_imitator") -> pd.DataFrame:
    """Each run's statistic quarter by quarter of its D updates, from one domain's curves:
    a run per row (index ``seed``, with ``variant`` too where the curves hold several),
    columns 1-4 the mean of ``column`` over each quarter of that run's iterations (quarter
    4 is :func:`last_quarter`'s).

    Raises:
        ValueError: curves of more than one domain (a run is known by variant and seed
            only within its domain).
    """
    if "env_id" in curves and curves["env_id"].nunique() > 1:
        raise ValueError(f"quarter_means takes one domain's curves; these hold "
                         f"{sorted(curves['env_id'].unique())}")
    several = "variant" in curves and curves["variant"].nunique() > 1
    keys = ["variant", "seed"] if several else ["seed"]
    means = curves.assign(quarter=_quarter(curves, keys)).groupby(keys + ["quarter"])[column].mean()
    return means.unstack("quarter")


def one_domain(rows: pd.DataFrame, curves: pd.DataFrame) -> pd.DataFrame:
    """``curves`` cut to the domain of ``rows`` (the shipped curves hold every domain's
    study; a run is known by variant and seed only within its domain).

    Raises:
        ValueError: ``rows`` span more than one domain.
    """
    if "env_id" not in curves or "env_id" not in rows:
        return curves
    domains = rows["env_id"].unique()
    if len(domains) > 1:
        raise ValueError(f"a study is one domain's; these rows hold {sorted(domains)}")
    return curves[curves["env_id"].isin(domains)]


def study_table(rows: pd.DataFrame, curves: pd.DataFrame | None = None,
                arms: dict[str, str] | None = None) -> pd.DataFrame:
    """One row per arm: seeds, normalised score mean and standard error over seeds, the
    difference from the first arm's mean (``vs_first``; the paper's D in :data:`ARMS`)
    with its 95% Welch-t interval and outcome (``results.compare_means``: "win" only when
    the whole interval is above 0), and (with ``curves``) D's accuracy on imitator stacks
    and the reward's spread over the last quarter of training.

    Args:
        rows: results rows of the study (one domain, budget and demo count), ``status`` ok.
        curves: :func:`collect_curves` of the same runs (with ``env_id``: any domains, cut
            to the rows' by :func:`one_domain`).
        arms: arm -> its rows' ``variant``, the first the reference; default
            :func:`arm_variants` of the rows' domain.
    """
    from ifo_kit.results import compare_means

    rows = rows.assign(variant=rows["variant"].fillna(""))
    if arms is None:
        domains = rows["env_id"].unique()
        if len(domains) != 1:
            raise ValueError(f"a study is one domain's; these rows hold {sorted(domains)}")
        arms = arm_variants(domains[0])
    tails = last_quarter(one_domain(rows, curves)) if curves is not None else None
    reference_variant = next(iter(arms.values()))
    reference = rows.loc[rows["variant"] == reference_variant, "normalized_score"].astype(float)
    out = []
    for arm, variant in arms.items():
        scores = rows.loc[rows["variant"] == variant].sort_values("seed")
        score = scores["normalized_score"].astype(float)
        entry = {"arm": arm, "variant": variant, "n_seeds": len(score),
                 "seeds": ",".join(str(int(s)) for s in scores["seed"]),
                 "mean": score.mean() if len(score) else np.nan,
                 "stderr": score.sem() if len(score) > 1 else np.nan,
                 "vs_first": score.mean() - reference.mean() if len(score) else np.nan,
                 "ci_low": np.nan, "ci_high": np.nan, "outcome": ""}
        if len(score) and variant != reference_variant and len(reference):
            # the kit's rule for a claim: a win needs the whole Welch-t interval above 0
            effect = compare_means(score.tolist(), reference.tolist(), arm)
            entry.update(ci_low=effect.ci_low, ci_high=effect.ci_high, outcome=effect.outcome)
        if tails is not None:
            mine = tails[tails["variant"] == variant]
            entry["d_acc_imitator_last_quarter"] = mine["acc_imitator"].mean()
            entry["reward_std_last_quarter"] = mine["reward_std"].mean()
        out.append(entry)
    return pd.DataFrame(out)


def run_statistics(rows: pd.DataFrame, curves: pd.DataFrame) -> pd.DataFrame:
    """One row per run: ``variant``, ``seed``, ``normalized_score`` and D's statistics over
    its last quarter of training (:func:`last_quarter`), for the runs in both frames.

    Raises:
        ValueError: a (variant, seed) with more than one results row, or rows of more than
            one domain.
    """
    scores = rows.assign(variant=rows["variant"].fillna(""))[["variant", "seed",
                                                              "normalized_score"]]
    scores = scores.astype({"seed": int, "normalized_score": float})
    if scores.duplicated(["variant", "seed"]).any():
        raise ValueError("more than one results row for a (variant, seed); pass one study")
    tails = last_quarter(one_domain(rows, curves)).astype({"seed": int})
    return scores.merge(tails, on=["variant", "seed"], how="inner")


def per_seed_markdown(rows: pd.DataFrame, arms: dict[str, str]) -> str:
    """Each seed's normalised score in each arm (columns in ``arms``' order; "–" where that
    arm did not run the seed), so arms are compared on the same seeds too."""
    rows = rows.assign(variant=rows["variant"].fillna(""))
    lines = ["| seed | " + " | ".join(arms) + " |", "|---|" + "---:|" * len(arms)]
    for seed in sorted(rows["seed"].astype(int).unique()):
        cells = []
        for variant in arms.values():
            score = rows.loc[(rows["variant"] == variant) & (rows["seed"] == seed),
                             "normalized_score"].astype(float)
            cells.append(f"{score.iloc[-1]:.3f}" if len(score) else "–")
        lines.append(f"| {seed} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def study_markdown(table: pd.DataFrame) -> str:
    """:func:`study_table` as a Markdown table (the README's)."""
    first = table["arm"].iloc[0] if len(table) else "the first arm"
    lines = [f"| arm | seeds | score mean ± SE | vs {first} (95% CI) | D acc. on imitator, "
             "last quarter | reward spread (std), last quarter |", "|---|---|---|---|---|---|"]
    for _, r in table.iterrows():
        se = f" ± {r['stderr']:.3f}" if np.isfinite(r["stderr"]) else ""
        acc = r.get("d_acc_imitator_last_quarter", np.nan)
        spread = r.get("reward_std_last_quarter", np.nan)
        if not r["n_seeds"]:
            lines.append(f"| {r['arm']} | - | not run | - | - | - |")
            continue
        versus = f"{r['vs_first']:+.3f}"
        if np.isfinite(r.get("ci_low", np.nan)):
            versus += f" [{r['ci_low']:+.2f}, {r['ci_high']:+.2f}] {r['outcome']}"
        lines.append(f"| {r['arm']} | {r['seeds']} | {r['mean']:.3f}{se} | {versus} | "
                     f"{'-' if not np.isfinite(acc) else f'{acc:.2f}'} | "
                     f"{'-' if not np.isfinite(spread) else f'{spread:.3f}'} |")
    return "\n".join(lines)
