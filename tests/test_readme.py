"""The README's result tables are what the kit prints from the committed result tables.

A number in the README that no longer matches ``ifo_kit/results/*.csv`` is a stale claim;
these tests fail on it, so a results row that lands without its README update is caught.
"""

from pathlib import Path

import pytest

from ifo_kit.methods import COMPARISON_METHODS
from ifo_kit.results import (SHIPPED_TABLE, aggregate, comparison_markdown, load_results,
                             paper_claims)
from ifo_kit.study import shipped_study, study_markdown, study_table

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def test_comparison_table_matches_the_shipped_rows():
    assert comparison_markdown(load_results(SHIPPED_TABLE)) in README


@pytest.mark.parametrize("env_id", ["Hopper-v5", "HalfCheetah-v5"])
def test_discriminator_study_table_matches_the_shipped_rows(env_id):
    rows, curves = shipped_study(env_id)
    assert study_markdown(study_table(rows, curves)) in README


def test_claim_verdicts_match_the_shipped_rows():
    for claim, verdict in paper_claims(load_results(SHIPPED_TABLE)).items():
        counts = verdict.counts
        assert (f"*{claim}*: **{verdict.verdict}** ({counts['win']} win, {counts['loss']} loss, "
                f"{counts['undecidable']} undecidable of {len(verdict.evidence)} compared cells)"
                ) in README
        for evidence in verdict.evidence:
            assert evidence.describe() in README


def test_aggregate_matches_the_shipped_rows():
    agg = aggregate(load_results(SHIPPED_TABLE), COMPARISON_METHODS, verbose=False)
    for _, r in agg.to_frame().iterrows():
        assert (f"| {r['method']} | {r['IQM']:.3f} | [{r['CI low']:.3f}, {r['CI high']:.3f}] |"
                in README), r["method"]
