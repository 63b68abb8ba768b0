import pytest

from ifo_kit.cli import build_parser
from ifo_kit.cli.common import UsageError
from ifo_kit.cli.train import _disc_options
from ifo_kit.results import variant_of


def test_disc_options_are_cast_to_the_fields_types():
    options = _disc_options(["random_shift=4", "spectral_norm=true", "gradient_penalty=10",
                             "channels=8,16,16", "epochs_per_iteration=0.5",
                             "steps_per_iteration=7"])
    assert options == {"random_shift": 4, "spectral_norm": True, "gradient_penalty": 10.0,
                       "channels": (8, 16, 16), "epochs_per_iteration": 0.5,
                       "steps_per_iteration": 7}
    with pytest.raises(UsageError, match="KEY=VALUE"):
        _disc_options(["random_shift"])
    with pytest.raises(UsageError, match="random_shift"):
        _disc_options(["shift=4"])


def test_method_options_are_cast_and_checked_by_the_methods_own_class():
    from ifo_kit.cli.train import _method_options

    assert _method_options("proprio-sac", ["learning_starts=1000", "absorbing=false",
                                           "net_arch=64,64", "disc_epochs=0.5"]) == {
        "learning_starts": 1000, "absorbing": False, "net_arch": (64, 64), "disc_epochs": 0.5}
    assert _method_options("tcn", ["tcn_steps=50"]) == {"tcn_steps": 50}
    assert _method_options("proprio", []) == {}
    with pytest.raises(UsageError, match="proprio has no options"):
        _method_options("proprio", ["x=1"])
    with pytest.raises(UsageError, match="KEY one of"):
        _method_options("proprio-sac", ["learningstarts=1"])
    with pytest.raises(UsageError, match="not a valid int"):
        _method_options("proprio-sac", ["learning_starts=soon"])
    with pytest.raises(UsageError, match="gamma"):
        _method_options("proprio-sac", ["gamma=1.5"])


def test_train_accepts_every_method_and_names_variants():
    parser = build_parser()
    # the names a user types, spelled out here: a renamed method must fail this test
    for method in ("proprio", "gaifo", "bco", "tcn", "gail", "gaifo-state", "proprio-sac"):
        args = parser.parse_args(["train", "--env", "Hopper-v5", "--method", method,
                                  "--out", "x"])
        assert args.method == method
    assert args.stack_stride == 1     # the paper's consecutive frames unless asked
    assert parser.parse_args(["train", "--env", "Hopper-v5", "--stack-stride", "4",
                              "--out", "x"]).stack_stride == 4
    config = {"disc": {"reward_form": "logit", "epochs_per_iteration": 1.0,
                       "random_shift": 4}, "render_substeps": 5}
    assert variant_of({"config": config}) == (
        "reward_form=logit;disc_epochs=1;random_shift=4;render_substeps=5")
    assert variant_of({"config": {"disc": {}, "render_substeps": 1}}) == ""
    # D's learning rate and a fixed step schedule are arms of the discriminator study
    assert variant_of({"config": {"disc": {"learning_rate": 1e-4,
                                           "steps_per_iteration": 8}}}) == (
        "disc_lr=0.0001;disc_steps=8")
    # a method's own options and PPO settings change what it learns: they name a variant
    # (epochs=30 is the default; BCO(alpha)'s rounds resolve to 3 and are named)
    assert variant_of({"method": "bco", "config": {"method_options": {
        "alpha": 0.5, "epochs": 30}}}) == "alpha=0.5;iterations=3"
    assert variant_of({"method": "proprio-sac", "config": {"method_options": {
        "net_arch": [64, 64], "absorbing": False}}}) == "net_arch=64/64;absorbing=False"
    # checkpoint spacing is bookkeeping, and JSON's lists equal the defaults' tuples
    assert variant_of({"method": "proprio-sac", "config": {"method_options": {
        "checkpoint_every": 1000, "net_arch": [256, 256]}}}) == ""
    assert variant_of({"method": "proprio", "config": {"ppo_overrides": {
        "n_steps": 512, "batch_size": 64}}}) == "ppo.batch_size=64;ppo.n_steps=512"
    # the controls that train no D: D's settings in their records name no variant
    for control in ("constant-reward", "task-reward"):
        assert variant_of({"method": "proprio-sac", "control": control, "config": {
            "disc": {"reward_form": "logit", "random_shift": 4}}}) == ""
    assert variant_of({"method": "proprio-sac", "control": "random-video", "config": {
        "disc": {"reward_form": "logit"}}}) == "reward_form=logit"


def test_the_methods_d_is_the_domains_and_every_other_method_keeps_the_papers():
    from dataclasses import asdict

    from ifo_kit.cli.train import _train_overrides
    from ifo_kit.discriminator import DiscriminatorConfig, default_disc_config
    from ifo_kit.domains import DOMAINS
    from ifo_kit.runs import ImitationConfig

    paper = DiscriminatorConfig()
    cheetah = default_disc_config("HalfCheetah-v5")
    assert (cheetah.random_shift, cheetah.reward_form) == (4, "logit")
    assert default_disc_config("Hopper-v5") == paper
    # the oracles refuse random shift, and GAIfO/TCN/SAC were not part of the study
    for method in ("gaifo", "tcn", "gail", "gaifo-state", "proprio-sac", "bco"):
        assert default_disc_config("HalfCheetah-v5", method) == paper
        assert ImitationConfig(env_id="HalfCheetah-v5", method=method).disc == paper
    assert ImitationConfig(env_id="HalfCheetah-v5").disc == cheetah
    for env_id in DOMAINS:  # every domain's options are fields of D
        default_disc_config(env_id)
    with pytest.raises(TypeError):
        default_disc_config("Hopper-v5", random_shfit=4)

    parser = build_parser()
    def disc(*argv):
        args = parser.parse_args(["train", "--env", "HalfCheetah-v5", "--out", "x", *argv])
        return _train_overrides(args).get("disc")
    assert disc() is None                                    # the config resolves it
    assert disc("--reward-form", "neg_log_d", "--disc-option", "random_shift=0") == paper
    gp = disc("--disc-option", "gradient_penalty=10")        # over the domain's D
    assert (gp.gradient_penalty, gp.random_shift, gp.reward_form) == (10.0, 4, "logit")
    assert disc("--method", "gaifo", "--disc-option", "gradient_penalty=10") == \
        DiscriminatorConfig(gradient_penalty=10.0)

    # a row's variant is read against its domain's and method's default D
    def variant(config, **record):
        return variant_of({"env_id": "HalfCheetah-v5", "method": "proprio",
                           "config": {"disc": asdict(config)}, **record})
    assert variant(cheetah) == ""
    assert variant(paper) == "reward_form=neg_log_d;random_shift=0"
    assert variant(paper, method="gaifo") == "" and variant(cheetah, method="gaifo") == (
        "reward_form=logit;random_shift=4")
    assert variant(paper, control="constant-reward") == ""   # that control trains no D

    # Walker2d-v5: the penalty and the replay are the default; the paper's D is a variant
    walker = default_disc_config("Walker2d-v5")
    assert (walker.gradient_penalty, walker.replay_size, walker.reward_form) == (
        10.0, 10240, "neg_log_d")
    assert default_disc_config("Walker2d-v5", "gaifo") == paper

    def walker_variant(config, **record):
        return variant_of({"env_id": "Walker2d-v5", "method": "proprio",
                           "config": {"disc": asdict(config)}, **record})
    assert walker_variant(walker) == ""
    assert walker_variant(paper) == "gradient_penalty=0.0;replay_size=0"
    assert walker_variant(DiscriminatorConfig(gradient_penalty=10.0, random_shift=4)) == (
        "random_shift=4;replay_size=0")
    assert walker_variant(paper, method="gaifo") == ""
    args = parser.parse_args(["train", "--env", "Walker2d-v5", "--out", "x", "--disc-option",
                              "gradient_penalty=10", "--disc-option", "replay_size=10240"])
    assert _train_overrides(args)["disc"] == walker   # asking for the default is the default


def test_train_help_names_every_domain_whose_d_is_not_the_papers(monkeypatch):
    """The help text reads the domain table, so a new domain default cannot leave it wrong."""
    from dataclasses import replace

    from ifo_kit import domains

    def train_help():
        return " ".join(_subcommands(build_parser())["train"].format_help().split())

    assert "HalfCheetah-v5: random_shift=4, reward_form=logit" in train_help()
    assert "Walker2d-v5: gradient_penalty=10.0, replay_size=10240" in train_help()
    assert "Hopper-v5:" not in train_help()
    tuned = dict(domains.DOMAINS, **{"Hopper-v5": replace(
        domains.DOMAINS["Hopper-v5"], method_disc={"gradient_penalty": 10})})
    monkeypatch.setattr(domains, "DOMAINS", tuned)
    assert "Hopper-v5: gradient_penalty=10" in train_help()


def _subcommands(parser):
    import argparse

    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices


def test_every_option_of_every_command_has_help_text():
    parser = build_parser()
    missing = [f"{name} {' '.join(a.option_strings) or a.dest}"
               for name, command in [("", parser), *_subcommands(parser).items()]
               for a in command._actions
               if a.dest != "command" and not (a.help or "").strip()]
    assert not missing, missing
    assert "--debug" in parser.format_help()


@pytest.mark.parametrize("argv, expected", [
    (["compare", "--env", "Hopper-v5", "Walker2d-v5"], ["Hopper-v5", "Walker2d-v5"]),
    (["compare", "--domains", "Hopper-v5"], ["Hopper-v5"]),
    (["sweep", "--envs", "Hopper-v5"], ["Hopper-v5"]),
    (["references", "--envs", "Hopper-v5"], ["Hopper-v5"]),
    (["references", "--env", "Hopper-v5"], ["Hopper-v5"]),
    (["bench", "capture", "--domains", "Hopper-v5"], ["Hopper-v5"]),
])
def test_env_is_one_option_with_the_old_spellings_as_aliases(argv, expected):
    assert build_parser().parse_args(argv).env == expected


@pytest.mark.parametrize("command, default_out", [("compare", "runs/compare"),
                                                  ("sweep", "runs/sweep")])
def test_the_results_table_lives_in_the_run_folder_by_default(command, default_out, tmp_path):
    from ifo_kit.cli.grid import _results_table

    parser = build_parser()
    args = parser.parse_args([command])
    assert args.out == default_out and _results_table(args) == f"{default_out}/results.csv"
    args = parser.parse_args([command, "--out", str(tmp_path / "grid")])
    assert _results_table(args) == str(tmp_path / "grid" / "results.csv")
    args = parser.parse_args([command, "--runs", str(tmp_path / "old")])  # old spelling
    assert args.out == str(tmp_path / "old")
    table = str(tmp_path / "elsewhere.csv")
    assert _results_table(parser.parse_args([command, "--results", table])) == table


def test_compare_seeds_take_ranges_and_lists_as_sweeps_do():
    from ifo_kit.cli.common import seeds

    parser = build_parser()
    for command in ("compare", "sweep"):
        args = parser.parse_args([command, "--seeds", "0-2", "7", "3,5"])
        assert seeds(args.seeds) == [0, 1, 2, 7, 3, 5]


def test_the_grid_takes_a_budget_controls_and_evaluation_episodes():
    parser = build_parser()
    for command in ("compare", "sweep"):
        args = parser.parse_args([command, "--methods", "--controls", "constant-reward",
                                  "--budget", "lesson", "--eval-episodes", "50"])
        assert (args.methods, args.controls, args.budget, args.eval_episodes) == (
            [], ["constant-reward"], "lesson", 50)
        args = parser.parse_args([command])
        assert (args.controls, args.budget, args.eval_episodes) == ([], "profile", None)
        for bad in (["--budget", "huge"], ["--controls", "alive"], ["--eval-episodes", "0"]):
            with pytest.raises(UsageError, match=bad[0]):
                parser.parse_args([command, *bad])


def test_a_dry_run_prints_the_plan_and_runs_nothing(tmp_path, capsys):
    from ifo_kit.cli import main

    out = tmp_path / "grid"
    assert main(["sweep", "--env", "InvertedPendulum-v5", "--methods", "proprio", "--demos",
                 "1", "10", "--seeds", "0-2", "--controls", "constant-reward", "--budget",
                 "lesson", "--out", str(out), "--dry-run"]) == 0
    printed = capsys.readouterr().out
    assert "9 cells: 0 done" in printed and "9 to run" in printed
    assert "constant-reward: proprio" in printed and "30000" in printed
    assert not out.exists()


@pytest.mark.slow
def test_compare_end_to_end_writes_its_table_inside_out(tmp_path, capsys):
    from ifo_kit.cli import main
    from ifo_kit.results import load_results

    out = tmp_path / "grid"
    argv = ["compare", "--env", "InvertedPendulum-v5", "--methods", "proprio", "--demos",
            "1", "--seeds", "0", "--steps", "512", "--out", str(out), "--no-progress"]
    assert main(argv) == 0
    rows = load_results(out / "results.csv")
    assert len(rows) == 1 and rows.iloc[0]["status"] == "ok"
    assert (out / "InvertedPendulum-v5" / "proprio_demos1_seed0_steps512" / "result.json").exists()
    assert "grid:" not in capsys.readouterr().err  # --no-progress: no bar
    assert main(argv) == 0  # rerun: the cell is done, nothing appended
    assert len(load_results(out / "results.csv", deduplicate=False)) == 1


@pytest.mark.slow
def test_evaluate_reproduces_a_runs_final_evaluation_and_says_how_episodes_ended(
        tmp_path, capsys):
    import json

    from ifo_kit.cli import main

    out = tmp_path / "run"
    assert main(["train", "--env", "InvertedPendulum-v5", "--demos", "1", "--steps", "512",
                 "--eval-episodes", "3", "--out", str(out), "--no-progress"]) == 0
    record = json.loads((out / "result.json").read_text())
    capsys.readouterr()
    assert main(["evaluate", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "3 episodes (reset seeds 900000-900002)" in printed
    assert "reproduces the recorded evaluation" in printed
    ended = round(record["eval_terminated_fraction"] * 3)
    assert f"ended by the env before the time limit: {ended} of 3" in printed
    # a record this policy did not make is called out
    (out / "result.json").write_text(json.dumps({**record, "return_mean":
                                                 2 * record["return_mean"] + 100}))
    assert main(["evaluate", str(out)]) == 0
    assert "DIFFERS FROM the recorded evaluation" in capsys.readouterr().out
    # fresh resets, as JSON
    assert main(["evaluate", str(out), "--episodes", "2", "--seed", "5", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["n_episodes"] == 2 and summary["seed"] == 5
    assert summary["terminated"] + summary["at_time_limit"] == 2
    assert summary["actions"] == "deterministic"


@pytest.mark.slow
def test_evaluate_sampled_draws_actions_and_repeats_with_its_seed(tmp_path, capsys,
                                                                  monkeypatch):
    import json

    from ifo_kit import evaluation
    from ifo_kit.cli import main

    out = tmp_path / "run"
    assert main(["train", "--env", "InvertedPendulum-v5", "--demos", "1", "--steps", "512",
                 "--eval-episodes", "3", "--out", str(out), "--no-progress"]) == 0
    asked, evaluate = [], evaluation.evaluate

    def spy(*args, **kwargs):
        asked.append(kwargs["deterministic"])
        return evaluate(*args, **kwargs)

    monkeypatch.setattr(evaluation, "evaluate", spy)
    capsys.readouterr()
    runs = []
    for _ in range(2):
        assert main(["evaluate", str(out), "--sampled", "--json"]) == 0
        runs.append(json.loads(capsys.readouterr().out))
    assert asked == [False, False] and runs[0]["actions"] == "sampled"
    assert runs[0] == runs[1]                          # torch seeded: the same draws
    assert main(["evaluate", str(out), "--sampled"]) == 0
    printed = capsys.readouterr().out
    # the record is of the mean action: no claim to reproduce (or differ from) it
    assert "sampled actions" in printed and "recorded evaluation" not in printed


def test_evaluate_reads_the_shipped_expert_and_refuses_a_folder_without_a_policy(
        tmp_path, capsys):
    from ifo_kit.cli import main

    assert main(["evaluate", "InvertedPendulum-v5", "--episodes", "2"]) == 0
    assert "ran to the time limit: 2" in capsys.readouterr().out   # the expert never falls
    assert main(["evaluate", str(tmp_path)]) == 2
    assert "neither a policy.zip" in capsys.readouterr().err
    assert main(["evaluate", "Hopper-v5", "--imitator", "--episodes", "1"]) == 0
    assert main(["evaluate", "InvertedPendulum-v5", "--imitator"]) == 2
    assert "no imitator shipped for 'InvertedPendulum-v5'" in capsys.readouterr().err


@pytest.mark.slow
def test_evaluate_reads_a_bco_run_whose_policy_reads_pixels(tmp_path, capsys):
    from ifo_kit.cli import main

    out = tmp_path / "bco"
    assert main(["train", "--env", "InvertedPendulum-v5", "--method", "bco", "--demos", "1",
                 "--steps", "512", "--eval-episodes", "2", "--out", str(out),
                 "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["evaluate", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "2 episodes (reset seeds 900000-900001)" in printed
    assert "reproduces the recorded evaluation" in printed


@pytest.mark.slow
def test_references_check_measures_the_stored_constants_again_and_writes_nothing(capsys):
    from ifo_kit import evaluation
    from ifo_kit.cli import main

    before = evaluation.REFERENCE_FILE.read_bytes()
    assert main(["references", "--check", "--env", "MountainCarContinuous-v0"]) == 0
    out = capsys.readouterr().out
    assert out.count("repeats") == 2 and "(100 episodes each)" in out
    assert evaluation.REFERENCE_FILE.read_bytes() == before


def test_references_check_names_a_constant_that_differs(tmp_path, monkeypatch, capsys):
    import dataclasses
    import json

    from ifo_kit import evaluation
    from ifo_kit.cli import main

    env_id = "MountainCarContinuous-v0"
    true = evaluation.load_references()[env_id]
    stored = json.loads(evaluation.REFERENCE_FILE.read_text())
    stored[env_id]["expert_return"] += 1.0            # as if the stack had changed since
    path = tmp_path / "reference_returns.json"
    path.write_text(json.dumps(stored))
    monkeypatch.setattr(evaluation, "REFERENCE_FILE", path)
    measured = []
    monkeypatch.setattr(evaluation, "measure_reference",   # today's measurement, no episodes
                        lambda env, expert, n, seed: measured.append((n, seed)) or
                        dataclasses.replace(true))
    assert main(["references", "--check", "--env", env_id, "--seed", "0"]) == 1
    out = capsys.readouterr().out
    assert "expert      92.2 stored,      91.2 now: differs by -1 (-1.1%)" in out
    assert out.count("repeats") == 1                   # the random return's
    assert measured == [(true.n_episodes, 0)]         # on the stored episodes' count
    assert json.loads(path.read_text()) == stored      # nothing written
    del stored[env_id]
    path.write_text(json.dumps(stored))
    assert main(["references", "--check", "--env", env_id]) == 1
    assert "no stored reference to check" in capsys.readouterr().out
