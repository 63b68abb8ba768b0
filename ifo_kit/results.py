"""Every run is data: one tidy table of result records, appended atomically.

A row is one run: (env_id, method, n_demos, seed, steps budget) plus its outcome. The
table is CSV so runs made anywhere can be concatenated; ``learning_curve`` is a JSON
list of ``[iteration, env_steps, normalized_return]``. Appends take an exclusive
``fcntl`` lock on a side file and rewrite the table through a temporary file and a
rename, so concurrent writers (two sweep workers) never interleave or truncate rows.

The kit's own measured comparison ships as ``ifo_kit/results/comparison.csv``.

On top of the table sit the kit's statistics, all over seeds (runs), never over
evaluation episodes:

- ``comparison_table`` / ``comparison_markdown``: per (domain, budget, method, demos) the
  mean normalised score, its standard error and seed count, beside the domain's survival
  level (the constant-reward control) and the margin over it.
- ``paper_claims``: the paper's three claims, each "held", "did not hold" or
  "undecidable", with the effects, Welch-t intervals and seed counts behind the verdict.
- ``aggregate``: the interquartile mean (IQM) with stratified bootstrap intervals over the
  domains every compared method ran, refusing strata with fewer than ``MIN_SEEDS`` runs.

Why the bootstrap is written here rather than taken from ``rliable`` (the field's library
for these statistics): rliable 1.2.0, its latest release, requires ``arch<8``, and arch
7.x fails at import under the pinned pandas 3 (``deprecate_kwarg`` changed signature), so
it does not install beside the pinned stack. ``rliable.library.StratifiedBootstrap``
resamples runs within each task, which is what ``bootstrap_ci(..., strata=...)`` does.
"""

from __future__ import annotations

import csv
import fcntl
import io
import json
import math
import os
import time
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import ClassVar

from ifo_kit.runs import atomic_write_text

SHIPPED_TABLE = Path(__file__).parent / "results" / "comparison.csv"
#: the discriminator study's runs (Hopper, 200k env steps): D options and camera changes
STUDY_TABLE = Path(__file__).parent / "results" / "discriminator_study.csv"

COLUMNS = ("env_id", "method", "n_demos", "seed", "steps", "profile", "control",
           "fixed_horizon", "status", "normalized_score", "normalized_score_stderr",
           "return_mean", "return_stderr", "eval_episodes", "env_steps", "wall_seconds",
           "learning_curve", "error", "finished_at", "variant", "expert")


def variant_of(record: dict) -> str:
    """The run's departures from the method's defaults that change what it learns, e.g.
    ``"reward_form=logit"`` (D's options), ``"alpha=0.5"`` (the method's own options,
    ``method_options``) or ``"ppo.n_steps=512"`` (PPO settings over the domain table's);
    ``""`` for the method as published. Part of a run's key, so a variant never replaces
    the default run's row."""
    config = record.get("config") or {}
    parts = []
    from ifo_kit.discriminator import DiscriminatorConfig
    from ifo_kit.methods import options_class

    disc, defaults = config.get("disc") or {}, DiscriminatorConfig()
    if disc.get("reward_form", defaults.reward_form) != defaults.reward_form:
        parts.append(f"reward_form={disc['reward_form']}")
    epochs = disc.get("epochs_per_iteration", defaults.epochs_per_iteration)
    if epochs != defaults.epochs_per_iteration:
        parts.append(f"disc_epochs={epochs:g}")
    if disc.get("learning_rate", defaults.learning_rate) != defaults.learning_rate:
        parts.append(f"disc_lr={disc['learning_rate']:g}")
    if disc.get("steps_per_iteration") is not None:
        parts.append(f"disc_steps={disc['steps_per_iteration']}")
    for option in ("spectral_norm", "gradient_penalty", "random_shift", "view_augment",
                   "replay_size"):
        if disc.get(option, getattr(defaults, option)) != getattr(defaults, option):
            parts.append(f"{option}={disc[option]}")
    options = options_class(record.get("method", ""))
    if options is not None:
        parts += options.departures(config.get("method_options"))
    parts += [f"ppo.{key}={value}" for key, value in
              sorted((config.get("ppo_overrides") or {}).items())]
    if config.get("render_substeps", 1) != 1:
        parts.append(f"render_substeps={config['render_substeps']}")
    if record.get("expert_camera"):
        parts.append(f"expert_camera={camera_change(record['env_id'], record['expert_camera'])}")
    return ";".join(parts)


def camera_change(env_id: str, camera: dict) -> str:
    """The fields of ``camera`` (a ``CameraSpec`` as a dict) that differ from the domain's
    camera, e.g. ``"azimuth:60,distance:3.2,robot_rgb:1/1/1"``."""
    import dataclasses

    from ifo_kit.domains import get_spec

    default = dataclasses.asdict(get_spec(env_id).camera)
    parts = []
    for key, value in camera.items():
        if key in default and _plain(value) != _plain(default[key]):
            shown = "/".join(f"{v:g}" for v in value) if isinstance(value, (list, tuple)) \
                else (f"{value:g}" if isinstance(value, (int, float)) else str(value))
            parts.append(f"{key}:{shown}")
    return ",".join(parts) or "domain"


def _plain(value):
    return [float(v) for v in value] if isinstance(value, (list, tuple)) else value


def record_to_row(record: dict, steps_budget: int | None = None, status: str = "ok",
                  error: str = "") -> dict:
    """A ``result.json`` record -> one table row (curve compressed to 3 numbers a point)."""
    curve = [[p["iteration"], p["env_steps"], p["normalized_return"]]
             for p in record.get("learning_curve", [])]
    row = {key: record.get(key, "") for key in COLUMNS}
    row.update(steps=steps_budget if steps_budget is not None else record.get("env_steps", ""),
               control=record.get("control") or "", status=status, error=error,
               learning_curve=json.dumps(curve), variant=variant_of(record),
               finished_at=time.strftime("%Y-%m-%dT%H:%M:%S"))
    return row


@contextmanager
def _locked(path: Path):
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path.with_name(path.name + ".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def append_rows(rows: list[dict], path: str | os.PathLike) -> None:
    """Append rows to the table at ``path`` (created with a header if missing)."""
    path = Path(path)
    with _locked(path):
        existing = path.read_text() if path.exists() else ""
        buffer = io.StringIO()
        # "\n" as the rows already there (read_text translates line ends): one style of
        # line end in the file, so a diff shows only the rows that changed
        writer = csv.DictWriter(buffer, fieldnames=COLUMNS, extrasaction="ignore",
                                lineterminator="\n")
        if existing and existing.split("\n", 1)[0] != ",".join(COLUMNS):
            # a table written by an older kit: rewrite it with today's columns
            old_rows = list(csv.DictReader(io.StringIO(existing)))
            existing = ""
            rows = old_rows + list(rows)
        if not existing:
            writer.writeheader()
        writer.writerows(rows)
        atomic_write_text(path, existing + buffer.getvalue())


def append_record(record: dict, path: str | os.PathLike, steps_budget: int | None = None) -> None:
    append_rows([record_to_row(record, steps_budget)], path)


RUN_KEY = ("env_id", "method", "n_demos", "seed", "steps", "control", "fixed_horizon",
           "variant")


def load_results(*paths, deduplicate: bool = True):
    """One DataFrame from one or more tables (``SHIPPED_TABLE`` if none given).

    With ``deduplicate``, a run recorded more than once (same ``RUN_KEY``, e.g. a rerun
    of a grid cell, or tables merged from two machines) keeps its latest row.
    """
    import pandas as pd

    paths = paths or (SHIPPED_TABLE,)
    frames = [pd.read_csv(p, keep_default_na=False, na_values=[""]) for p in paths
              if Path(p).exists()]
    if not frames:
        return pd.DataFrame(columns=COLUMNS)
    table = pd.concat(frames, ignore_index=True)
    table["control"] = table["control"].fillna("")
    if "variant" not in table:
        table["variant"] = ""
    table["variant"] = table["variant"].fillna("")
    if "expert" not in table:
        table["expert"] = ""
    table["expert"] = table["expert"].fillna("").astype(str)
    table["stale"] = stale_rows(table)
    if deduplicate:
        table = table.drop_duplicates(subset=list(RUN_KEY), keep="last").reset_index(drop=True)
    return table


def curve_of(row) -> list[tuple[int, int, float]]:
    return [tuple(point) for point in json.loads(row["learning_curve"] or "[]")]


def iqm(values) -> float:
    """Interquartile mean: the mean of the middle 50% (Agarwal et al. 2021)."""
    import numpy as np

    values = np.sort(np.asarray(values, dtype=float))
    n = len(values)
    if n == 0:
        return float("nan")
    lo, hi = int(np.floor(0.25 * n)), int(np.ceil(0.75 * n))
    return float(values[lo:hi].mean()) if hi > lo else float(values.mean())


def bootstrap_ci(values, statistic=iqm, n_resamples: int = 2000, confidence: float = 0.95,
                 seed: int = 0, strata=None) -> tuple[float, float]:
    """Percentile bootstrap confidence interval of ``statistic``; with ``strata`` (one
    label per value, e.g. the domain) each resample draws within every stratum."""
    import numpy as np

    values = np.asarray(values, dtype=float)
    rng = np.random.default_rng(seed)
    groups = [np.arange(len(values))] if strata is None else [
        np.flatnonzero(np.asarray(strata) == s) for s in dict.fromkeys(strata)]
    stats = []
    for _ in range(n_resamples):
        index = np.concatenate([rng.choice(g, size=len(g)) for g in groups])
        stats.append(statistic(values[index]))
    alpha = (1 - confidence) / 2
    return float(np.quantile(stats, alpha)), float(np.quantile(stats, 1 - alpha))


def shipped_expert(env_id: str) -> str | None:
    """Fingerprint of the expert the kit ships for ``env_id`` (None if it ships none)."""
    return _shipped_experts().get(env_id)


def _shipped_experts() -> dict:
    global _SHIPPED_EXPERTS
    if _SHIPPED_EXPERTS is None:
        from ifo_kit.experts import PRETRAINED_DIR, load_expert

        _SHIPPED_EXPERTS = {path.parent.name: load_expert(path.parent).fingerprint
                            for path in sorted(PRETRAINED_DIR.glob("*/policy.zip"))}
    return _SHIPPED_EXPERTS


_SHIPPED_EXPERTS: dict | None = None


def stale_rows(table):
    """Boolean Series: rows whose demos came from another expert than the one the kit
    ships now for that domain (the ``expert`` column holds ``Expert.fingerprint``).

    A replaced expert makes every row of its domain stale: those scores are normalised
    against, and imitate, a different policy. Stale rows stay in the table (history) but
    never enter a figure, a claim or a comparison. A row with no fingerprint (a table from
    before fingerprints) is stale where the kit ships an expert, since its provenance
    cannot be checked; domains the kit ships no expert for are never stale.
    """
    import pandas as pd

    experts = table["expert"].fillna("").astype(str) if "expert" in table else \
        pd.Series("", index=table.index)
    shipped = table["env_id"].map(lambda env_id: shipped_expert(str(env_id)))
    return shipped.notna() & (experts != shipped.fillna(""))


def _current(table):
    """Rows made with the shipped experts (see :func:`stale_rows`)."""
    stale = table["stale"] if "stale" in table else stale_rows(table)
    return table[~stale.astype(bool)]


def published_runs(table):
    """Finished ("ok") runs of the methods as published, with the shipped experts' demos:
    no controls, no variants, no stale rows."""
    table = _current(table)
    variant = table["variant"].fillna("") if "variant" in table else ""
    return table[(table["status"] == "ok") & (table["control"].fillna("") == "")
                 & (variant == "")]


SURVIVAL_CONTROL = "constant-reward"


#: the policy of the survival-level control: the method's MLP over the state
SURVIVAL_POLICY_METHOD = "proprio"


def survival_runs(table, method: str = SURVIVAL_POLICY_METHOD):
    """Finished runs of the constant-reward control (reward +1 per step where episodes end
    on failure, -1 where they end at a goal; no discriminator, no demonstration): what a
    policy earns by the episode's length alone. Its score is the domain's survival level.
    The control watches no video, but its score is normalised by the shipped expert's
    return, so its rows are stale too when that expert is replaced.

    Args:
        method: whose policy ran the control: "proprio" (the state MLP: the survival level
            every figure and margin uses) or, e.g., "gaifo" (its CNN over frames: what a
            pixel policy learns to earn in the same budget, reported beside GAIfO)."""
    table = _current(table)
    variant = table["variant"].fillna("") if "variant" in table else ""
    return table[(table["status"] == "ok") & (table["control"].fillna("") == SURVIVAL_CONTROL)
                 & (variant == "") & (table["method"] == method)]


# ---------------------------------------------------------------------------------------
# Uncertainty of a mean over seeds
# ---------------------------------------------------------------------------------------

#: fewest seeds (runs) a cell needs before the kit states an uncertainty for it: below
#: this, a standard error over seeds is too unreliable to decide anything.
MIN_SEEDS = 3
#: confidence level of every interval the kit reports
CONFIDENCE = 0.95
#: a mean normalised score at or above ``1 - CEILING_TOLERANCE`` imitates the expert fully;
#: when both sides of a comparison are there, the domain cannot tell them apart.
CEILING_TOLERANCE = 0.02


def mean_and_stderr(values) -> tuple[float, float, int]:
    """Mean, standard error of the mean (``std(ddof=1) / sqrt(n)``) and ``n`` of ``values``
    (NaNs dropped). The standard error is NaN for fewer than 2 values."""
    import numpy as np

    values = np.asarray(values, dtype=float)
    values = values[~np.isnan(values)]
    n = len(values)
    mean = float(values.mean()) if n else float("nan")
    stderr = float(values.std(ddof=1) / np.sqrt(n)) if n > 1 else float("nan")
    return mean, stderr, n


def _t_two_sided_coverage(t: float, df: int) -> float:
    """P(|T| <= t) for Student's t with integer ``df`` (Abramowitz & Stegun 26.7.3-4)."""
    theta = math.atan(t / math.sqrt(df))
    sin, cos2 = math.sin(theta), math.cos(theta) ** 2
    if df % 2 == 1:  # odd: 2/pi (theta + sin cos (1 + 2/3 cos^2 + 2*4/(3*5) cos^4 + ...))
        term, series = 1.0, 1.0 if df > 1 else 0.0
        for k in range(1, (df - 1) // 2):
            term *= cos2 * (2 * k) / (2 * k + 1)
            series += term
        return 2 / math.pi * (theta + sin * math.cos(theta) * series)
    term, series = 1.0, 1.0  # even: sin (1 + 1/2 cos^2 + 1*3/(2*4) cos^4 + ...)
    for k in range(1, df // 2):
        term *= cos2 * (2 * k - 1) / (2 * k)
        series += term
    return sin * series


def t_quantile(confidence: float, df: float) -> float:
    """Half-width multiplier of a two-sided Student-t interval: ``t`` with
    ``P(|T_df| <= t) = confidence``. A fractional ``df`` (Welch) is rounded down, which
    widens the interval a little (the conservative side). E.g. ``t_quantile(0.95, 2)``
    is 4.303, ``t_quantile(0.95, 10)`` is 2.228."""
    df = max(int(df + 1e-9), 1)  # the tolerance keeps a float 3.9999999 at 4
    lo, hi = 0.0, 1e7
    for _ in range(200):  # bisection: the coverage grows monotonically with t
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if _t_two_sided_coverage(mid, df) < confidence else (lo, mid)
    return (lo + hi) / 2


WIN, LOSS, UNDECIDED = "win", "loss", "undecidable"


@dataclass(frozen=True)
class Effect:
    """One comparison behind a claim: ``effect = mean(a) - mean(b)`` over seeds, with a
    Welch-t confidence interval.

    Attributes:
        label: what is compared, e.g. ``"Hopper-v5, 300000 steps, 10 demos: proprio - gaifo"``.
        effect: mean(a) - mean(b), in the unit of the samples (normalised score, iterations).
        ci_low, ci_high: the ``CONFIDENCE`` interval of the effect (NaN when none is stated).
        n_a, n_b: seeds on each side.
        outcome: ``"win"`` (the whole interval is above 0), ``"loss"`` (the whole interval is
            below 0) or ``"undecidable"``.
        reason: why an outcome is undecidable (at the ceiling, too few seeds, the interval
            contains 0), "" otherwise.
    """

    label: str
    effect: float
    ci_low: float
    ci_high: float
    n_a: int
    n_b: int
    outcome: str
    reason: str = ""

    def describe(self) -> str:
        """One line: label, effect, interval, seeds, outcome (and why)."""
        interval = ("no CI" if math.isnan(self.ci_low) else
                    f"{CONFIDENCE:.0%} CI [{self.ci_low:+.3f}, {self.ci_high:+.3f}]")
        why = f" ({self.reason})" if self.reason else ""
        return (f"{self.label}: {self.effect:+.3f}, {interval}, n = {self.n_a} vs "
                f"{self.n_b} -> {self.outcome}{why}")


def compare_means(a, b, label: str, ceiling: float | None = None) -> Effect:
    """Is ``mean(a)`` above ``mean(b)`` beyond the uncertainty over seeds?

    Args:
        a, b: per-seed values of the two sides (e.g. normalised scores).
        label: names the comparison in reports.
        ceiling: when given and both means are at or above ``ceiling - CEILING_TOLERANCE``,
            the comparison is undecidable: both sides reached what the domain can show.

    Returns:
        An ``Effect``. ``"win"``/``"loss"`` only when each side has at least ``MIN_SEEDS``
        seeds and the Welch-t interval of the difference excludes 0; a tie is never a win.
    """
    import numpy as np

    mean_a, se_a, n_a = mean_and_stderr(a)
    mean_b, se_b, n_b = mean_and_stderr(b)
    effect = mean_a - mean_b

    def undecided(reason, low=float("nan"), high=float("nan")):
        return Effect(label, effect, low, high, n_a, n_b, UNDECIDED, reason)

    if ceiling is not None and min(mean_a, mean_b) >= ceiling - CEILING_TOLERANCE:
        return undecided(f"both at the ceiling: means >= {ceiling - CEILING_TOLERANCE:.2f}")
    if min(n_a, n_b) < MIN_SEEDS:
        return undecided(f"fewer than {MIN_SEEDS} seeds on a side")
    var_a, var_b = se_a ** 2, se_b ** 2
    if var_a + var_b == 0:  # every seed scored the same on both sides
        outcome = WIN if effect > 0 else LOSS if effect < 0 else UNDECIDED
        return Effect(label, effect, effect, effect, n_a, n_b, outcome,
                      "" if effect else "identical scores")
    # Welch-Satterthwaite degrees of freedom of the difference of two means
    df = (var_a + var_b) ** 2 / (var_a ** 2 / (n_a - 1) + var_b ** 2 / (n_b - 1))
    half = t_quantile(CONFIDENCE, df) * float(np.sqrt(var_a + var_b))
    low, high = effect - half, effect + half
    if low > 0:
        return Effect(label, effect, low, high, n_a, n_b, WIN)
    if high < 0:
        return Effect(label, effect, low, high, n_a, n_b, LOSS)
    return undecided("the CI contains 0", low, high)


# ---------------------------------------------------------------------------------------
# The paper's three claims
# ---------------------------------------------------------------------------------------

HELD, NOT_HELD = "held", "did not hold"
#: the paper says "outperforms the baselines in almost all cases": the share of compared
#: cells that must be strict wins for a claim to hold
HOLD_SHARE = 0.8


@dataclass(frozen=True)
class ClaimVerdict:
    """A claim tested on a results table.

    Attributes:
        claim: the claim in words.
        verdict: ``"held"``, ``"did not hold"`` or ``"undecidable"``.
        evidence: the comparisons it rests on, one ``Effect`` each.
        rule: how the evidence was turned into the verdict.

    Unpacks as ``(verdict, summary)``, so
    ``for claim, (verdict, summary) in paper_claims(table).items(): print(...)`` works.
    """

    claim: str
    verdict: str
    evidence: tuple[Effect, ...]
    rule: str

    @property
    def counts(self) -> dict[str, int]:
        """Number of compared cells per outcome: {"win": .., "loss": .., "undecidable": ..}."""
        return {o: sum(e.outcome == o for e in self.evidence) for o in (WIN, LOSS, UNDECIDED)}

    @property
    def summary(self) -> str:
        """The rule, the outcome counts and one line per comparison."""
        counts = ", ".join(f"{n} {o}" for o, n in self.counts.items())
        lines = [f"{self.rule}; {counts}" if self.evidence else f"{self.rule}; no comparable runs"]
        return "\n".join(lines + [f"  {e.describe()}" for e in self.evidence])

    def __iter__(self):
        return iter((self.verdict, self.summary))


def verdict_of(effects) -> str:
    """Turn per-cell outcomes into a verdict on a claim over N cells.

    ``held`` when the wins alone reach ``HOLD_SHARE * N``; ``did not hold`` when even
    counting every undecidable cell as a win could not reach it (the losses decide);
    ``undecidable`` otherwise, and when there is no cell to compare.
    """
    outcomes = [e.outcome for e in effects]
    if not outcomes:
        return UNDECIDED
    needed = HOLD_SHARE * len(outcomes)
    wins, undecided = outcomes.count(WIN), outcomes.count(UNDECIDED)
    if wins >= needed:
        return HELD
    if wins + undecided < needed:
        return NOT_HELD
    return UNDECIDED


def _scores_by_cell(table, method: str) -> dict:
    """{(env_id, steps, n_demos): per-seed normalised scores} of one method."""
    rows = table[table["method"] == method]
    return {key: cell["normalized_score"].to_numpy(dtype=float)
            for key, cell in rows.groupby(["env_id", "steps", "n_demos"])}


def claim_beats_baselines(table) -> ClaimVerdict:
    """Claim 1: proprio's final score is above each video-only baseline's (GAIfO, BCO, TCN),
    compared in every (domain, budget, demos) cell where both ran. Oracles (GAIL,
    GAIfO-state) are not the paper's baselines: they read privileged data. A win must be
    strict beyond the uncertainty; cells where both imitate the expert fully (normalised
    score 1.0) are undecidable."""
    from ifo_kit.methods import VIDEO_METHODS

    table = published_runs(table)
    proprio = _scores_by_cell(table, "proprio")
    effects = []
    for baseline in VIDEO_METHODS[1:]:
        for key, scores in sorted(_scores_by_cell(table, baseline).items()):
            if key in proprio:
                env_id, steps, n = key
                effects.append(compare_means(
                    proprio[key], scores, f"{env_id}, {steps} steps, {n} demos: proprio - "
                    f"{baseline}", ceiling=1.0))
    return ClaimVerdict(
        "proprio beats the baselines", verdict_of(effects), tuple(effects),
        f"held if proprio wins strictly in >= {HOLD_SHARE:.0%} of (cell, baseline) pairs")


def first_reach(curve, threshold: float) -> tuple[float, bool]:
    """Iterations until a learning curve first reaches ``threshold``.

    Args:
        curve: ``[(iteration, env_steps, normalized_return), ...]`` as ``curve_of`` gives.

    Returns:
        (iteration, reached). A curve that never reaches it gives its last iteration and
        ``False``: a lower bound on the true count (censored).
    """
    for iteration, _, score in curve:
        if score >= threshold:
            return float(iteration), True
    return (float(curve[-1][0]) if curve else float("nan")), False


def claim_learns_faster(table, env_id: str = "InvertedPendulum-v5",
                        threshold: float = 0.95) -> ClaimVerdict:
    """Claim 2: proprio reaches ``threshold`` (normalised return of the evaluation during
    training) in fewer iterations than GAIfO on ``env_id`` (the paper's Figure 4 domain).
    Runs are pooled over the (budget, demos) cells where both methods ran.

    effect = mean(GAIfO's iterations) - mean(proprio's): positive means proprio is faster.
    A run that never reaches the threshold counts its last iteration (a lower bound), and
    a verdict never rests on such a bound in its own favour: a censored proprio run rules
    out a win, a censored GAIfO run rules out a loss.
    """
    table = published_runs(table)
    rows = table[table["env_id"] == env_id]
    cell = rows["steps"].astype(str) + "/" + rows["n_demos"].astype(str)  # (budget, demos)
    shared = set(cell[rows["method"] == "proprio"]) & set(cell[rows["method"] == "gaifo"])
    rule = f"held if proprio needs fewer iterations to {threshold:g} than GAIfO beyond the CI"
    claim = f"proprio learns faster than GAIfO on {env_id}"
    if not shared:
        return ClaimVerdict(claim, UNDECIDED, (), rule)
    reach = {method: [first_reach(curve_of(row), threshold) for _, row in
                      rows[(rows["method"] == method) & cell.isin(shared)].iterrows()]
             for method in ("proprio", "gaifo")}
    effect = compare_means([i for i, _ in reach["gaifo"]], [i for i, _ in reach["proprio"]],
                           f"{env_id}: iterations to {threshold:g}, GAIfO - proprio")
    censored = {m: sum(not ok for _, ok in reach[m]) for m in reach}
    favoured = {WIN: "proprio", LOSS: "gaifo"}.get(effect.outcome)
    if favoured and censored[favoured]:
        effect = replace(effect, outcome=UNDECIDED, reason=f"{censored[favoured]} {favoured} "
                         f"run(s) never reached {threshold:g}")
    return ClaimVerdict(claim, verdict_of([effect]), (effect,), rule)


def claim_more_demos_help(table) -> ClaimVerdict:
    """Claim 3: proprio's final score rises from its fewest to its most demonstration
    videos, per (domain, budget). A rise must be strict beyond the uncertainty; a domain
    where both ends imitate the expert fully (normalised score 1.0) is undecidable."""
    table = published_runs(table)
    effects = []
    rows = table[table["method"] == "proprio"]
    for (env_id, steps), cells in rows.groupby(["env_id", "steps"]):
        counts = sorted(cells["n_demos"].unique())
        if len(counts) < 2:
            continue
        scores = {n: cells[cells["n_demos"] == n]["normalized_score"] for n in counts}
        effects.append(compare_means(
            scores[counts[-1]], scores[counts[0]],
            f"{env_id}, {steps} steps: {counts[-1]} demos - {counts[0]} demos", ceiling=1.0))
    return ClaimVerdict(
        "more demos help", verdict_of(effects), tuple(effects),
        f"held if the score rises strictly in >= {HOLD_SHARE:.0%} of (domain, budget) cells")


def paper_claims(table, threshold: float = 0.95) -> dict[str, ClaimVerdict]:
    """Test the paper's three claims on a results table (published runs only: no controls,
    no variants).

    Returns:
        {claim: ClaimVerdict} for "proprio beats the baselines", "proprio learns faster
        than GAIfO on InvertedPendulum" and "more demos help". Each verdict is "held",
        "did not hold" or "undecidable", with the effects, intervals and seed counts
        behind it (``verdict.evidence``; ``verdict.summary`` prints them).
    """
    learns_faster = claim_learns_faster(table, "InvertedPendulum-v5", threshold)
    return {"proprio beats the baselines": claim_beats_baselines(table),
            "proprio learns faster than GAIfO on InvertedPendulum": learns_faster,
            "more demos help": claim_more_demos_help(table)}


# ---------------------------------------------------------------------------------------
# The comparison table: every score beside the survival level
# ---------------------------------------------------------------------------------------

COMPARISON_COLUMNS = ("env_id", "steps", "method", "n_demos", "mean", "stderr", "n_seeds",
                      "survival", "survival_stderr", "survival_n", "margin", "margin_stderr")


def _domain_order(env_id: str) -> int:
    from ifo_kit.domains import PAPER_DOMAINS

    return PAPER_DOMAINS.index(env_id) if env_id in PAPER_DOMAINS else len(PAPER_DOMAINS)


def comparison_table(table):
    """Per (domain, budget, method, demos): the normalised score over seeds beside the
    domain's survival level.

    Columns (``COMPARISON_COLUMNS``):
        env_id, steps (the run's env-step budget), method, n_demos;
        mean, stderr, n_seeds: mean normalised score, its standard error over seeds
            (NaN for one seed) and the number of seeds;
        survival, survival_stderr, survival_n: the same for the constant-reward control
            on the same domain and budget (NaN where it was not run);
        margin, margin_stderr: mean - survival and ``sqrt(stderr^2 + survival_stderr^2)``.

    Rows are the published runs (no controls, no variants), ordered by the paper's domain
    order, budget, the kit's method order, demos.
    """
    import numpy as np
    import pandas as pd

    from ifo_kit.methods import METHODS

    survival = {key: mean_and_stderr(rows["normalized_score"])
                for key, rows in survival_runs(table).groupby(["env_id", "steps"])}
    records = []
    for (env_id, steps, method, n), rows in published_runs(table).groupby(
            ["env_id", "steps", "method", "n_demos"]):
        mean, stderr, n_seeds = mean_and_stderr(rows["normalized_score"])
        s_mean, s_err, s_n = survival.get((env_id, steps), (np.nan, np.nan, 0))
        records.append({
            "env_id": env_id, "steps": int(steps), "method": method, "n_demos": int(n),
            "mean": mean, "stderr": stderr, "n_seeds": n_seeds, "survival": s_mean,
            "survival_stderr": s_err, "survival_n": s_n, "margin": mean - s_mean,
            "margin_stderr": float(np.hypot(stderr, s_err))})
    frame = pd.DataFrame(records, columns=list(COMPARISON_COLUMNS))
    order = list(METHODS)
    frame = frame.assign(
        _domain=frame["env_id"].map(_domain_order),
        _method=frame["method"].map(lambda m: order.index(m) if m in order else len(order)))
    return (frame.sort_values(["_domain", "env_id", "steps", "_method", "n_demos"])
            .drop(columns=["_domain", "_method"]).reset_index(drop=True))


def _pm(mean: float, stderr: float) -> str:
    if math.isnan(mean):
        return "n/a"
    return f"{mean:.3f}" if math.isnan(stderr) else f"{mean:.3f} ± {stderr:.3f}"


def comparison_markdown(table) -> str:
    """The comparison table as Markdown, one section per (domain, budget): each method's
    score (mean ± standard error over seeds), seeds, and margin over the survival level.

    A results table's survival levels measured where no method has run yet (same domain
    and budget) are listed after the methods' sections, so a control is never hidden.

    Args:
        table: a results table (``load_results``) or a ``comparison_table`` frame.
    """
    from ifo_kit.methods import PRIVILEGED_METHODS

    frame = table if "margin" in table else comparison_table(table)
    alone = [] if "margin" in table else _survival_without_methods(table, frame)
    if frame.empty and not alone:
        return "No published runs.\n"

    sections = []
    for (env_id, steps), rows in frame.groupby(["env_id", "steps"], sort=False):
        first = rows.iloc[0]
        survival = ("not measured (no constant-reward control at this budget)"
                    if first["survival_n"] == 0 else
                    f"{_pm(first['survival'], first['survival_stderr'])} "
                    f"({int(first['survival_n'])} constant-reward run(s))")
        lines = [f"**{env_id}**, {steps:,} env steps. Survival level: {survival}.", "",
                 "| method | demos | seeds | normalised score | margin over survival |",
                 "|---|---:|---:|---:|---:|"]
        for _, row in rows.iterrows():
            name = f"{row['method']} (oracle)" if row["method"] in PRIVILEGED_METHODS else \
                row["method"]
            margin = _pm(row["margin"], row["margin_stderr"])
            lines.append(f"| {name} | {row['n_demos']} | {row['n_seeds']} | "
                         f"{_pm(row['mean'], row['stderr'])} | {margin} |")
        sections.append("\n".join(lines))
    for env_id, steps, rows in alone:
        mean, stderr, n = mean_and_stderr(rows["normalized_score"])
        sections.append(f"**{env_id}**, {steps:,} env steps. Survival level: "
                        f"{_pm(mean, stderr)} ({n} constant-reward run(s)); no method has "
                        "run at this budget yet.")
    return "\n\n".join(sections) + "\n"


def _survival_without_methods(table, frame) -> list:
    """[(env_id, steps, control rows)] of the survival levels at a (domain, budget) that
    ``frame`` (the methods' comparison) has no row for, in the paper's domain order."""
    measured = {(e, int(s)) for e, s in zip(frame["env_id"], frame["steps"])}
    found = [(env_id, int(steps), rows)
             for (env_id, steps), rows in survival_runs(table).groupby(["env_id", "steps"])
             if (env_id, int(steps)) not in measured]
    return sorted(found, key=lambda item: (_domain_order(item[0]), item[1]))


# ---------------------------------------------------------------------------------------
# The aggregate: IQM over domains with stratified bootstrap intervals
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Aggregate:
    """IQM of normalised scores per method over the same domains and runs per domain.

    Attributes:
        methods: the compared methods, in order.
        domains: the strata: the domains every method ran (same for every method).
        n_demos: the demonstration count every aggregated run used.
        steps: {domain: the env-step budget aggregated there}.
        runs_per_stratum: runs (seeds) per domain, the same for every method.
        iqm: {method: interquartile mean over its ``runs_per_stratum * len(domains)`` runs}.
        ci: {method: (low, high)}, the stratified-bootstrap ``CONFIDENCE`` interval.
        excluded: why each left-out domain or run was left out.
        survival: (IQM, (low, high)) of the constant-reward control (:func:`survival_runs`)
            over the same domains, budgets and runs per domain: the aggregate's survival
            level, drawn beside the methods and never counted as one; ``None`` where a
            domain lacks that many control runs (``excluded`` says which).
    """

    methods: tuple[str, ...]
    domains: tuple[str, ...]
    n_demos: int
    steps: dict
    runs_per_stratum: int
    iqm: dict
    ci: dict
    excluded: tuple[str, ...]
    survival: tuple[float, tuple[float, float]] | None = None

    #: the label of the survival level's row in :meth:`to_frame`
    SURVIVAL_LABEL: ClassVar[str] = "survival level (constant-reward control)"

    def to_frame(self):
        """One row per method: method, IQM, CI low, CI high, domains, runs per domain;
        then the survival level's row, when there is one."""
        import pandas as pd

        entries = [(m, self.iqm[m], self.ci[m]) for m in self.methods]
        if self.survival is not None:
            entries.append((self.SURVIVAL_LABEL, self.survival[0], self.survival[1]))
        return pd.DataFrame([{"method": m, "IQM": centre, "CI low": ci[0], "CI high": ci[1],
                              "domains": len(self.domains),
                              "runs per domain": self.runs_per_stratum}
                             for m, centre, ci in entries])


def _largest_shared_demos(rows, methods) -> int:
    shared = set.intersection(*(set(rows[rows["method"] == m]["n_demos"]) for m in methods))
    if not shared:
        raise ValueError(f"no demonstration count that all of {list(methods)} ran")
    return int(max(shared))


def aggregate(table, methods, n_demos: int | None = None, n_resamples: int = 2000,
              seed: int = 0, verbose: bool = True) -> Aggregate:
    """IQM with stratified bootstrap confidence intervals (Agarwal et al. 2021), computed
    only where the comparison is fair.

    1. Published runs of ``methods`` at one demonstration count (``n_demos``; default the
       largest count every method ran).
    2. Strata are domains. A domain enters only if every method ran it at the same budget
       (the largest such budget when there are several). Methods are never aggregated
       over different sets of domains.
    3. A domain where some method has fewer than ``MIN_SEEDS`` runs is **excluded, with
       the reason printed** (and kept in ``Aggregate.excluded``): such a stratum is never
       bootstrapped. If no domain is left, ``ValueError`` says why each was excluded.
    4. Every domain contributes the same number of runs for every method: the smallest
       count over (method, domain), keeping the lowest seeds, so that no domain weighs
       more than another in the IQM.

    Args:
        table: a results table (``load_results``).
        methods: the methods to compare, e.g. ``METHODS``.
        n_resamples, seed: bootstrap resamples and the generator's seed.
        verbose: print why domains or runs were left out.
    """
    rows = published_runs(table)
    rows = rows[rows["method"].isin(methods)]
    methods = tuple(methods)
    missing = [m for m in methods if m not in set(rows["method"])]
    if missing:
        raise ValueError(f"no published runs of {missing}: cannot compare {list(methods)}")
    n_demos = _largest_shared_demos(rows, methods) if n_demos is None else int(n_demos)
    domains = sorted(set(rows["env_id"]), key=_domain_order)
    rows = rows[rows["n_demos"] == n_demos]
    excluded, steps, counts = [], {}, {}
    for env_id in domains:
        here = rows[rows["env_id"] == env_id]
        budgets = set.intersection(*(set(here[here["method"] == m]["steps"]) for m in methods))
        if not budgets:
            ran = sorted(set(here["method"]))
            excluded.append(f"{env_id}: not every method ran it at {n_demos} demos at one "
                            f"budget (ran: {ran})")
            continue
        budget = max(budgets)
        if len(budgets) > 1:
            excluded.append(f"{env_id}: budgets {sorted(budgets - {budget})} left out; "
                            f"aggregating {budget} steps")
        count = {m: int(((here["method"] == m) & (here["steps"] == budget)).sum())
                 for m in methods}
        few = {m: c for m, c in count.items() if c < MIN_SEEDS}
        if few:
            excluded.append(f"{env_id}: fewer than {MIN_SEEDS} runs for {few}: not bootstrapped")
            continue
        steps[env_id], counts[env_id] = budget, count
    if not steps:
        raise ValueError("no domain where every method has >= {} runs at {} demos:\n  {}"
                         .format(MIN_SEEDS, n_demos, "\n  ".join(excluded)))
    per_stratum = min(min(c.values()) for c in counts.values())
    for env_id, count in counts.items():
        for method, c in count.items():
            if c > per_stratum:
                excluded.append(f"{env_id}: {method} uses its {per_stratum} lowest seeds of "
                                f"{c}, so every domain weighs the same")
    if verbose:
        for reason in excluded:
            print(f"aggregate: {reason}")
    centre, interval = {}, {}
    for method in methods:
        scores, strata = [], []
        for env_id, budget in steps.items():
            cell = rows[(rows["env_id"] == env_id) & (rows["steps"] == budget)
                        & (rows["method"] == method)].sort_values("seed").head(per_stratum)
            scores += list(cell["normalized_score"].astype(float))
            strata += [env_id] * per_stratum
        centre[method] = iqm(scores)
        interval[method] = bootstrap_ci(scores, n_resamples=n_resamples,
                                        confidence=CONFIDENCE, seed=seed, strata=strata)
    survival = None
    control = survival_runs(table)
    cells = {env_id: control[(control["env_id"] == env_id) & (control["steps"] == budget)]
             .sort_values("seed").head(per_stratum) for env_id, budget in steps.items()}
    short = [env_id for env_id, cell in cells.items() if len(cell) < per_stratum]
    if short:
        excluded.append(f"survival level not aggregated: fewer than {per_stratum} control "
                        f"runs at the aggregated budget in {short}")
        if verbose:
            print(f"aggregate: {excluded[-1]}")
    else:
        scores = [float(x) for cell in cells.values() for x in cell["normalized_score"]]
        strata = [env_id for env_id in cells for _ in range(per_stratum)]
        survival = (iqm(scores), bootstrap_ci(scores, n_resamples=n_resamples,
                                              confidence=CONFIDENCE, seed=seed, strata=strata))
    return Aggregate(methods, tuple(steps), n_demos, steps, per_stratum, centre, interval,
                     tuple(excluded), survival)
