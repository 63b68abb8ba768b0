"""Synthetic results tables for the tests of ifo_kit.results and ifo_kit.plotting."""

from ifo_kit.results import append_rows, load_results, record_to_row, shipped_expert


def run(env_id, method, n_demos, seed, score, steps=300_000, control=None, variant="",
        reach=None, last=10):
    """One table row. The learning curve has ``last`` evaluations (one per iteration) at
    0.2 that jump to ``score`` from iteration ``reach`` on (never when ``reach`` is None)."""
    curve = [{"iteration": it, "env_steps": 1024 * it,
              "normalized_return": score if reach is not None and it >= reach else 0.2}
             for it in range(1, last + 1)]
    row = record_to_row({"env_id": env_id, "method": method, "n_demos": n_demos, "seed": seed,
                         "profile": "full", "control": control, "normalized_score": score,
                         "normalized_score_stderr": 0.01, "learning_curve": curve},
                        steps_budget=steps)
    # made with the expert the kit ships (rows of another expert are stale)
    return {**row, "variant": variant, "expert": shipped_expert(env_id) or ""}


def make_table(directory, rows):
    """Write ``rows`` to a table under ``directory`` and load it as the kit does."""
    directory.mkdir(parents=True, exist_ok=True)
    append_rows(rows, directory / "table.csv")
    return load_results(directory / "table.csv")
