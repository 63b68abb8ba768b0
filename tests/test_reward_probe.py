import json
from dataclasses import asdict

import numpy as np
import pandas as pd
import pytest

from ifo_kit.demos import VideoDemos
from ifo_kit.discriminator import DiscriminatorConfig, DiscriminatorTrainer
from ifo_kit.envs import frame_stacks
from ifo_kit.research.reward_probe import (OWN_FILM, episode_logits, episode_rewards,
                                           load_run_discriminator, probe_rewards, probe_runs)
from ifo_kit.runs import save_checkpoint

ENV = "InvertedPendulum-v5"


def _video(level: int, steps: int, seed: int) -> np.ndarray:
    """(steps + 1, 64, 64) uint8 frames around a grey level, with a moving bar."""
    rng = np.random.default_rng(seed)
    frames = rng.normal(level, 10, size=(steps + 1, 64, 64)).clip(0, 255)
    for t in range(steps + 1):
        frames[t, :, (2 * t) % 64] = 255
    return frames.astype(np.uint8)


def _fake_run(folder, trainer, config, method="proprio", control=None, stack_stride=1):
    """A run folder as ``train`` leaves it, as far as the probe reads it."""
    folder.mkdir(parents=True, exist_ok=True)
    record = {"env_id": ENV, "method": method,
              "config": {"disc": asdict(config), "control": control,
                         "stack_stride": stack_stride, "render_substeps": 1}}
    (folder / "result.json").write_text(json.dumps(record))
    save_checkpoint(folder / "reward_model.pt", trainer.state_dict())   # as a run saves D
    return folder


@pytest.fixture(scope="module")
def trained():
    """A D trained to call bright video the expert's and dark video the imitator's;
    spectral norm on, so its weights load only into a D rebuilt with the run's config."""
    config = DiscriminatorConfig(channels=(8, 8, 8), hidden=32, spectral_norm=True,
                                 random_shift=2)
    expert, imitator = _video(190, 60, 0), _video(60, 60, 1)
    trainer = DiscriminatorTrainer(frame_stacks(expert, 3), config, seed=0)
    for _ in range(40):   # to a loss of about 0.06
        trainer.update(frame_stacks(imitator, 3), steps=4)
    return trainer, config


@pytest.mark.slow
def test_a_run_folders_d_is_rebuilt_with_its_config_and_stride(trained, tmp_path):
    trainer, config = trained
    d = load_run_discriminator(_fake_run(tmp_path / "run", trainer, config, stack_stride=3))
    assert d.env_id == ENV and d.stack_stride == 3 and d.frames_per_step == 1
    assert d.model.config.spectral_norm and d.model.config.channels == (8, 8, 8)
    video = _video(120, 40, 2)
    logits = episode_logits(d, video)
    assert logits.shape == (40,)   # one per control step
    # the same numbers as the trained D on the stacks its run would have made (stride 3)
    np.testing.assert_allclose(logits, trainer.model.logits(frame_stacks(video, 3)).numpy(),
                               rtol=1e-5, atol=1e-5)
    assert not np.allclose(logits, trainer.model.logits(frame_stacks(video, 1)).numpy())


def test_the_probe_pays_the_expert_like_film_more_and_sums_per_step_rewards(trained, tmp_path):
    trainer, config = trained
    d = load_run_discriminator(_fake_run(tmp_path / "run", trainer, config, stack_stride=3))
    bright = VideoDemos(ENV, [_video(190, 50, 10), _video(190, 30, 11)])
    dark = VideoDemos(ENV, [_video(60, 50, 12), _video(60, 30, 13)])
    table = probe_rewards(d, {"bright": bright, "dark": dark})
    assert list(table.index) == ["bright", "dark"]
    assert table.loc["bright", "episodes"] == 2 and table.loc["bright", "length"] == 40
    # -log D > 0 always, and more of it where D says "expert"
    assert table.loc["bright", "learned_return"] > 5 * table.loc["dark", "learned_return"] > 0
    assert table.loc["bright", "called_expert"] > 0.9 > 0.1 > table.loc["dark", "called_expert"]
    per_episode = [episode_rewards(d, v).sum() for v in bright.videos]
    assert table.loc["bright", "learned_return"] == pytest.approx(np.mean(per_episode))
    assert table.loc["bright", "learned_return_se"] == pytest.approx(
        np.std(per_episode, ddof=1) / np.sqrt(2))
    assert np.isnan(table.loc["bright", "score"])   # video only: no true return


def test_the_logit_reward_form_pays_either_sign(trained, tmp_path):
    trainer, config = trained
    logit = DiscriminatorConfig(**{**asdict(config), "reward_form": "logit"})
    d = load_run_discriminator(_fake_run(tmp_path / "run", trainer, logit, stack_stride=3))
    video = _video(60, 30, 14)
    np.testing.assert_allclose(episode_rewards(d, video), -episode_logits(d, video))
    assert episode_rewards(d, video).mean() < 0 < episode_rewards(d, _video(190, 30, 15)).mean()


def test_runs_without_a_video_d_and_mismatched_films_are_refused(trained, tmp_path):
    trainer, config = trained
    with pytest.raises(FileNotFoundError, match="only a finished run folder"):
        load_run_discriminator(tmp_path)
    for method, control in (("proprio", "task-reward"), ("proprio", "constant-reward"),
                            ("bco", None), ("gaifo-state", None), ("gaifo", None)):
        folder = _fake_run(tmp_path / f"{method}-{control}", trainer, config, method, control)
        with pytest.raises(ValueError, match="has no video discriminator the probe can read"):
            load_run_discriminator(folder)
    d = load_run_discriminator(_fake_run(tmp_path / "run", trainer, config))
    with pytest.raises(ValueError, match="is of Hopper-v5"):
        probe_rewards(d, {"other": VideoDemos("Hopper-v5", [_video(100, 10, 0)])})
    with pytest.raises(ValueError, match="2 frames per control step"):
        probe_rewards(d, {"fast": VideoDemos(ENV, [_video(100, 20, 0)], frames_per_step=2)})


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    from ifo_kit import make_env
    from ifo_kit.demos import record_demos
    from ifo_kit.evaluation import RandomPolicy
    from ifo_kit.train import train_imitator

    folder = tmp_path_factory.mktemp("probe") / "run"
    demos = record_demos(RandomPolicy(make_env(ENV).action_space, seed=0), ENV, 3, seed=0,
                         progress=False)
    train_imitator(ENV, demos.video_only(), steps=512, seed=0, out_dir=folder,
                   ppo_overrides={"n_steps": 256, "batch_size": 64}, eval_episodes=2,
                   curve_episodes=1, progress_bar=False)
    return folder


@pytest.mark.slow
def test_probe_runs_films_the_expert_the_run_and_named_policies(tiny_run):
    table = probe_runs([tiny_run], {"the expert again": ENV}, episodes=2, progress=False)
    assert list(table["film"]) == ["the expert, new episodes",
                                   "the expert, its demos' resets", "the expert again",
                                   "the run's own policy"]
    assert set(table["run"]) == {"run"} and (table["episodes"] == 2).all()
    assert (table["seed"] == 0).all() and (table["env_id"] == ENV).all()
    assert table["variant"].str.contains("n_steps=256").all()   # the tiny PPO settings
    rows = table.set_index("film")
    # the shipped expert balances for the whole episode; a 512-step learner does not
    assert rows.loc["the expert, new episodes", "score"] > 0.9
    assert rows.loc["the run's own policy", "length"] < rows.loc[
        "the expert, new episodes", "length"]
    assert (table["learned_return"] > 0).all()   # the paper's reward, -log D > 0


def test_the_probe_command_prints_a_table_and_refuses_a_bad_film(tiny_run, capsys, tmp_path):
    from ifo_kit.cli import main

    assert main(["probe", str(tiny_run), "--film", "no-equals-sign"]) == 2
    assert "--film takes NAME=POLICY" in capsys.readouterr().err
    assert main(["probe", str(tmp_path)]) == 2
    assert "only a finished run folder" in capsys.readouterr().err
    out_csv = tmp_path / "probe.csv"
    assert main(["probe", str(tiny_run), "--episodes", "1", "--no-progress",
                 "--csv", str(out_csv)]) == 0
    printed = capsys.readouterr().out
    assert "what its final D pays" in printed and "the run's own policy" in printed
    assert len(pd.read_csv(out_csv)) == 3


@pytest.mark.slow
def test_each_kept_d_is_shown_the_learner_of_its_point_and_the_last_is_the_final_d(tiny_run):
    from ifo_kit.research.reward_probe import (EXPERT_FILM, LEARNER_FILM, over_training_summary,
                                               probe_over_training)

    record = json.loads((tiny_run / "result.json").read_text())
    points = [p["env_steps"] for p in record["learning_curve"]]
    assert len(points) == 2
    table = probe_over_training(tiny_run, {"the expert again": ENV}, episodes=2,
                                progress=False)
    assert table["env_steps"].tolist() == [s for s in points for _ in range(3)]
    assert set(table["run"]) == {"run"} and (table["seed"] == 0).all()
    assert table["variant"].str.contains("n_steps=256").all()
    assert table["film"].tolist() == [EXPERT_FILM, "the expert again", LEARNER_FILM] * 2
    first, last = (table[table["env_steps"] == s].set_index("film") for s in points)
    # the expert is filmed once and shown to every D; the D's differ
    assert first.loc[EXPERT_FILM, "score"] == last.loc[EXPERT_FILM, "score"] > 0.9
    assert first.loc[EXPERT_FILM, "reward_per_step"] != last.loc[EXPERT_FILM, "reward_per_step"]
    # the last kept D and policy are the final ones: the final-D probe, same resets
    final = probe_runs([tiny_run], episodes=2, progress=False).set_index("film")
    for column in ("reward_per_step", "learned_return", "called_expert"):
        assert last.loc[EXPERT_FILM, column] == pytest.approx(final.loc[EXPERT_FILM, column])
        assert last.loc[LEARNER_FILM, column] == pytest.approx(final.loc[OWN_FILM, column])
    summary = over_training_summary(table)
    assert summary["env_steps"].tolist() == points and set(summary["run"]) == {"run"}
    assert summary["expert_over_learner"].tolist() == pytest.approx(
        (summary["expert_reward"] / summary["learner_reward"]).tolist())
    assert summary["learner_reward"].iloc[-1] == pytest.approx(
        final.loc[OWN_FILM, "reward_per_step"])
    # two runs' rows stay apart
    both = over_training_summary(pd.concat([table, table.assign(run="other", seed=1)]))
    assert both["run"].tolist() == ["other", "other", "run", "run"]


def test_a_kept_d_loads_while_the_run_is_unfinished_and_a_missing_step_is_named(tiny_run,
                                                                               tmp_path):
    import shutil

    from ifo_kit.research.reward_probe import kept_discriminators

    unfinished = tmp_path / "unfinished"
    shutil.copytree(tiny_run, unfinished)
    (unfinished / "result.json").unlink()        # as during training: config from checkpoint
    steps = [s for s, _ in kept_discriminators(unfinished)]
    d = load_run_discriminator(unfinished, steps[0])
    assert d.env_id == ENV and d.record["seed"] == 0 and d.record["method"] == "proprio"
    with pytest.raises(FileNotFoundError, match="only a finished run folder"):
        load_run_discriminator(unfinished)
    with pytest.raises(FileNotFoundError, match=f"kept no D at 999 .* kept D at {steps[0]}"):
        load_run_discriminator(unfinished, 999)
    assert kept_discriminators(tmp_path) == []


def test_the_probe_command_over_training_prints_one_row_a_point(tiny_run, capsys):
    from ifo_kit.cli import main

    assert main(["probe", str(tiny_run), str(tiny_run), "--over-training"]) == 2
    assert "--over-training probes one run folder, got 2" in capsys.readouterr().err
    assert main(["probe", str(tiny_run), "--over-training", "--episodes", "1",
                 "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "the D kept at each curve point" in printed and "expert_over_learner" in printed
    rows = [line.split()[0] for line in printed.splitlines()[1:]]
    assert [r for r in rows if r.isdigit()] == ["256", "512"]   # one row a curve point


def test_probe_markdown_gives_each_arms_median_and_range_and_leaves_out_arms_not_run():
    from ifo_kit.research.reward_probe import OWN_FILM, probe_markdown

    rows = []
    for variant, seed, expert_r, own_r, own_score in (("a=1", 0, 8.0, 0.1, 0.2),
                                                      ("a=1", 1, 6.0, 0.3, 0.1),
                                                      ("a=1", 2, 7.0, 0.2, 0.4),
                                                      ("b=2", 0, 9.0, 0.0, 0.05)):
        rows += [{"variant": variant, "seed": seed, "film": "the expert", "score": 1.0,
                  "reward_per_step": expert_r, "called_expert": 0.9},
                 {"variant": variant, "seed": seed, "film": OWN_FILM, "score": own_score,
                  "reward_per_step": own_r, "called_expert": 0.0}]
    text = probe_markdown(pd.DataFrame(rows), {"arm A": "a=1", "arm B": "b=2", "arm C": "c=3"})
    assert "arm A (seeds 0,1,2) | arm B (seeds 0) |" in text and "arm C" not in text
    assert "| the expert | 1.000 | 7.00 [6.00, 8.00] | 9.00 |" in text
    assert f"| {OWN_FILM} | each run's, below | 0.20 [0.10, 0.30] | 0.00 |" in text
    assert "| (the run's own policy: its score) | | 0.20 [0.10, 0.40] | 0.05 |" in text
    assert "| the expert | 1.000 | 0.90 [0.90, 0.90] | 0.90 |" in text   # called expert


def test_the_over_training_table_gives_each_quarters_median_over_seeds():
    from ifo_kit.research.reward_probe import over_training_markdown

    # seed s, point i (1..8): learner reward i * (s + 1) / 10, expert 2; two points a quarter
    summary = pd.DataFrame([{"run": f"r{s}", "seed": s, "env_steps": 1000 * i,
                             "learner_score": 0.1 * i, "learner_reward": i * (s + 1) / 10,
                             "expert_reward": 2.0, "expert_over_learner": 20 / (i * (s + 1))}
                            for s in (0, 1, 2) for i in range(1, 9)])
    lines = over_training_markdown(summary).splitlines()
    assert lines[0].startswith("| quarter of training (seeds 0,1,2) | the learner's score |")
    assert len(lines) == 2 + 4
    # quarter 1 holds points 1 and 2: learner reward means 0.15, 0.30, 0.45 over the seeds
    assert lines[2].startswith("| 1 (0k-2k) | 0.15 [0.15, 0.15] | 0.30 [0.15, 0.45] | "
                               "2.00 [2.00, 2.00] |")
    assert lines[5].startswith("| 4 (6k-8k) | 0.75 [0.75, 0.75] | 1.50 [0.75, 2.25] |")
    # with the ranking, a last column: rho is -1 in the first half of training, +1 after
    ranking = summary[["run", "seed", "env_steps"]].assign(
        rho=np.where(summary["env_steps"] <= 4000, -1.0, 1.0))
    lines = over_training_markdown(summary, ranking).splitlines()
    assert lines[0].endswith("| D ranks the learner's policies (rho) |")
    assert lines[2].endswith("| -1.00 [-1.00, -1.00] |")
    assert lines[5].endswith("| 1.00 [1.00, 1.00] |")


@pytest.mark.slow
def test_every_policy_shows_each_d_every_kept_policy_filmed_once(tiny_run, capsys, tmp_path):
    from ifo_kit.cli import main
    from ifo_kit.research.reward_probe import LEARNER_FILM, probe_over_training

    diagonal = probe_over_training(tiny_run, episodes=2, progress=False)
    table = probe_over_training(tiny_run, episodes=2, progress=False, every_policy=True)
    points = sorted(set(table["env_steps"]))
    for steps in points:
        shown = table[table["env_steps"] == steps].set_index("film")
        assert shown["film_steps"].dropna().tolist() == points   # every kept policy
        other = next(k for k in points if k != steps)
        assert shown.loc[f"the learner at {other}", "film_steps"] == other
        assert shown.loc[LEARNER_FILM, "film_steps"] == steps
        # the diagonal is what the plain probe measures on the same resets
        same = diagonal[(diagonal["env_steps"] == steps)].set_index("film")
        assert shown.loc[LEARNER_FILM, "reward_per_step"] == pytest.approx(
            same.loc[LEARNER_FILM, "reward_per_step"])
    # written to CSV and read back, the table is the same (NA steps, "" variants kept)
    from ifo_kit.research.reward_probe import load_over_training
    table.to_csv(tmp_path / "t.csv", index=False)
    again = load_over_training(tmp_path / "t.csv")
    assert again["film_steps"].isna().sum() == table["film_steps"].isna().sum() > 0
    assert again["film_steps"].dropna().tolist() == table["film_steps"].dropna().tolist()
    # one arm of a table that holds several
    table.assign(variant="other").iloc[:3].pipe(
        lambda other: pd.concat([table, other])).to_csv(tmp_path / "two.csv", index=False)
    arm = load_over_training(tmp_path / "two.csv", variant=table["variant"].iloc[0])
    assert len(arm) == len(table) and set(arm["variant"]) == set(table["variant"])
    with pytest.raises(ValueError, match="its variants"):
        load_over_training(tmp_path / "two.csv", variant="none such")
    # policy k's film is the same film in every D's rows (filmed once)
    k = points[0]
    films = table[table["film_steps"] == k]
    assert films["score"].nunique() == 1 and films["length"].nunique() == 1
    # the final D alone, shown every kept policy: the every-policy table's last point
    final = probe_over_training(tiny_run, episodes=2, progress=False, final_d=True)
    last = table[table["env_steps"] == points[-1]].reset_index(drop=True)
    assert final["env_steps"].tolist() == [points[-1]] * len(last)
    assert final["film"].tolist() == last["film"].tolist()
    np.testing.assert_allclose(final["reward_per_step"], last["reward_per_step"])
    assert main(["probe", str(tiny_run), "--every-policy"]) == 2
    assert "--every-policy and --final-d need --over-training" in capsys.readouterr().err
    assert main(["probe", str(tiny_run), "--over-training", "--every-policy",
                 "--episodes", "1", "--no-progress"]) == 0
    assert "how each D ranks the run's own kept policies" in capsys.readouterr().out


def test_the_ranking_says_whether_each_d_pays_the_better_policies_more():
    from ifo_kit.research.reward_probe import EXPERT_FILM, LEARNER_FILM, ranking_over_training

    scores = {1: 0.1, 2: 0.2, 3: 0.3}
    paid = {1: {1: 0.3, 2: 0.5, 3: 0.7},    # D at point 1 pays the better ones more
            2: {1: 0.5, 2: 0.4, 3: 0.3},    # D at 2 pays worse ones more
            3: {1: 0.9, 2: 0.5, 3: 0.1}}
    rows = [row for d, pays in paid.items() for row in _d_rows("r", "", 0, pays, scores, d)]
    table = pd.DataFrame(rows).astype({"film_steps": "Int64"})
    ranking = ranking_over_training(table, n_permutations=200).set_index("env_steps")
    assert ranking["rho"].tolist() == pytest.approx([1.0, -1.0, -1.0])
    assert ranking["policies"].tolist() == [3, 3, 3]
    assert ranking["better"].tolist() == [2, 1, 0]
    assert ranking.loc[1, "better_paid_more"] == 1.0 and ranking.loc[2, "better_paid_more"] == 0.0
    assert np.isnan(ranking.loc[3, "better_paid_more"])   # nothing scores above the last
    with pytest.raises(ValueError, match="every_policy=True"):
        ranking_over_training(table[table["film"].isin([EXPERT_FILM, LEARNER_FILM])])


def _d_rows(run, variant, seed, pays, scores, steps=3):
    """Rows of probe_over_training(every_policy=True) at one point: the D of ``steps``
    shown the expert and each kept policy k, paying ``pays[k]`` to a policy scoring
    ``scores[k]`` (with final_d=True, the whole table of a run)."""
    from ifo_kit.research.reward_probe import EXPERT_FILM, LEARNER_FILM

    rows = [{"run": run, "variant": variant, "seed": seed, "env_steps": steps,
             "film": EXPERT_FILM, "film_steps": pd.NA, "reward_per_step": 2.0, "score": 1.0}]
    rows += [{"run": run, "variant": variant, "seed": seed, "env_steps": steps,
              "film": LEARNER_FILM if k == steps else f"the learner at {k}", "film_steps": k,
              "reward_per_step": pays[k], "score": scores[k]} for k in pays]
    return rows


def test_the_final_ranking_pairs_each_runs_rho_with_its_evaluated_score():
    from ifo_kit.research.reward_probe import final_ranking, final_ranking_markdown

    scores = {1: 0.1, 2: 0.2, 3: 0.3}
    up, down, flat_up = {1: 0.1, 2: 0.2, 3: 0.3}, {1: 0.3, 2: 0.2, 3: 0.1}, {1: 0.1, 2: 0.3, 3: 0.2}
    rows = (_d_rows("a0", "A", 0, up, scores) + _d_rows("a1", "A", 1, flat_up, scores)
            + _d_rows("b0", "B", 0, down, scores))
    table = pd.DataFrame(rows).astype({"film_steps": "Int64"})
    runs = pd.DataFrame({"variant": ["A", "A", "B", "C"], "seed": [0, 1, 0, 0],
                         "normalized_score": [0.7, 0.5, 0.1, 0.9]})
    final = final_ranking(table, runs).set_index("run")
    assert final.loc[["a0", "a1", "b0"], "rho"].tolist() == pytest.approx([1.0, 0.5, -1.0])
    # the score is the evaluated one from runs, not the probe's films
    assert final.loc[["a0", "a1", "b0"], "score"].tolist() == [0.7, 0.5, 0.1]
    text = final_ranking_markdown(final.reset_index(), {"arm B": "B", "arm C": "C", "arm A": "A"},
                                  n_permutations=200)
    lines = text.splitlines()
    assert lines[2] == "| arm B (0) | -1.00 | 0.100 |"      # arms in the given order
    assert lines[3] == "| arm A (0,1) | 1.00, 0.50 | 0.700, 0.500 |"
    assert "arm C" not in text                                # no run: left out
    assert "Over the 3 runs" in text and "Spearman 1.00" in text
    # the correlation line counts only the arms shown
    extra = pd.DataFrame([{"run": "d0", "variant": "D", "seed": 0, "rho": -1.0, "p": 0.1,
                           "policies": 3, "score": 0.9}])
    text = final_ranking_markdown(pd.concat([final.reset_index(), extra]),
                                  {"arm A": "A", "arm B": "B"}, n_permutations=200)
    assert "Over the 3 runs" in text and "Spearman 1.00" in text   # with d0: 4 runs, lower
    # two D's of one run, or a run with no (or two) rows in runs, are refused
    later = pd.DataFrame(_d_rows("a0", "A", 0, up, scores, steps=2)).astype(
        {"film_steps": "Int64"})
    with pytest.raises(ValueError, match="final D alone"):
        final_ranking(pd.concat([table, later]), runs)
    with pytest.raises(ValueError, match="b0"):
        final_ranking(table, runs[runs["variant"] != "B"])
    with pytest.raises(ValueError, match="a0"):
        final_ranking(table, pd.concat([runs, runs.iloc[:1]]))


def test_the_shipped_final_ranking_holds_one_final_d_per_run_of_the_walker_arms():
    from ifo_kit.research.reward_probe import FINAL_RANKING_TABLE, final_ranking, load_over_training
    from ifo_kit.research.study import WALKER_1M_ARMS, full_budget_study

    table = load_over_training(FINAL_RANKING_TABLE)
    runs, _ = full_budget_study()
    final = final_ranking(table, runs)
    assert set(final["variant"]) <= set(WALKER_1M_ARMS.values())
    assert final["run"].is_unique and (final["policies"] >= 20).all()
    assert final["rho"].between(-1, 1).all()
