"""ifo_kit.runs: run identity, checkpoints that load with weights_only, RNG state, thread
count."""

import random

import numpy as np
import pytest
import torch

from ifo_kit.demos import VideoDemos
from ifo_kit.runs import (CheckpointError, ImitationConfig, check_same_run, load_checkpoint,
                          plain_data, rng_state, run_identity, save_checkpoint,
                          set_rng_state, torch_threads)

ENV = "InvertedPendulum-v5"


def _video(n_episodes: int = 2, value: int = 0) -> VideoDemos:
    return VideoDemos(ENV, [np.full((9, 64, 64), value + i, np.uint8)
                            for i in range(n_episodes)])


def test_checkpoint_round_trip_holds_only_tensors_and_plain_data(tmp_path):
    state = {"weights": torch.arange(3.0), "mean": np.array([0.5, 1.5]),
             "count": np.float64(2.0), "rng": np.random.default_rng(0).bit_generator.state,
             "rows": [{"loss": np.float32(0.25), "name": "a"}], "pair": (1, None)}
    save_checkpoint(tmp_path / "c.pt", state)
    loaded = torch.load(tmp_path / "c.pt", weights_only=True)  # raises on pickled objects
    assert torch.equal(loaded["weights"], torch.arange(3.0))
    np.testing.assert_array_equal(np.asarray(loaded["mean"]), [0.5, 1.5])
    assert type(loaded["count"]) is float and loaded["rows"][0]["loss"] == 0.25
    assert loaded["pair"] == (1, None) and loaded["rng"] == state["rng"]
    with pytest.raises(TypeError, match="plain data only, not object"):
        plain_data({"bad": object()})


def test_rng_state_restores_python_numpy_and_torch_draws(tmp_path):
    save_checkpoint(tmp_path / "rng.pt", {"rng": rng_state()})
    expected = (random.random(), np.random.rand(3), torch.rand(2))
    set_rng_state(load_checkpoint(tmp_path / "rng.pt")["rng"])
    assert random.random() == expected[0]
    np.testing.assert_array_equal(np.random.rand(3), expected[1])
    assert torch.equal(torch.rand(2), expected[2])


def test_torch_threads_sets_the_count_and_restores_the_callers_even_on_error():
    before = torch.get_num_threads()
    target = 1 if before != 1 else 2
    with torch_threads(target):
        assert torch.get_num_threads() == target
    assert torch.get_num_threads() == before
    with pytest.raises(RuntimeError, match="inside"):
        with torch_threads(target):
            raise RuntimeError("inside")
    assert torch.get_num_threads() == before
    with pytest.raises(ValueError, match="threads must be >= 1"):
        with torch_threads(0):
            pass


@pytest.mark.parametrize("corruption", ["truncated", "empty", "garbage"])
def test_a_corrupt_checkpoint_is_one_line_naming_the_file_and_the_fix(tmp_path, corruption):
    path = tmp_path / "checkpoint.pt"
    save_checkpoint(path, {"policy": {"w": torch.zeros(1000)}, "iteration": 3})
    data = path.read_bytes()
    path.write_bytes({"truncated": data[:len(data) // 2], "empty": b"",
                      "garbage": b"not a checkpoint at all\n" * 20}[corruption])
    with pytest.raises(CheckpointError) as error:
        load_checkpoint(path)
    message = str(error.value)
    assert "\n" not in message and str(path) in message
    assert "delete" in message and "another out_dir" in message


def test_a_checkpoint_of_something_else_is_refused(tmp_path):
    save_checkpoint(tmp_path / "c.pt", {"weights": torch.zeros(2)})
    with pytest.raises(CheckpointError, match="no iteration"):
        load_checkpoint(tmp_path / "c.pt", required=("iteration",))


def test_a_pickled_object_is_never_unpickled(tmp_path):
    class Payload:
        def __reduce__(self):
            return (print, ("pickled code ran",))

    torch.save({"iteration": Payload()}, tmp_path / "c.pt")
    with pytest.raises(CheckpointError, match="not a readable checkpoint"):
        load_checkpoint(tmp_path / "c.pt")


def test_run_identity_covers_config_demo_count_and_video():
    config = ImitationConfig(env_id=ENV, steps=1024)
    base = run_identity(config, _video())
    assert base["config.disc.reward_form"] == "neg_log_d" and base["n_demos"] == 2
    assert run_identity(config, _video(value=7))["demo_video_sha256"] != base["demo_video_sha256"]
    grown = run_identity(ImitationConfig(env_id=ENV, steps=4096, eval_episodes=3), _video())
    check_same_run(base, grown, "run/checkpoint.pt")  # more steps, other eval: the same run


def test_a_different_run_is_refused_in_one_line_listing_every_difference():
    config = ImitationConfig(env_id=ENV, steps=1024)
    base = run_identity(config, _video())
    config.disc.reward_form, config.seed = "logit", 3
    other = run_identity(config, _video(n_episodes=1))
    with pytest.raises(ValueError) as error:
        check_same_run(base, other, "run/checkpoint.pt")
    message = str(error.value)
    assert "\n" not in message and message.startswith("run/checkpoint.pt belongs to a run with")
    for expected in ("disc.reward_form='neg_log_d'", "seed=0", "n_demos=2",
                     "demo_video_sha256="):
        assert expected in message
    assert "'logit'" in message and "use another out_dir" in message
    shorter = run_identity(ImitationConfig(env_id=ENV, steps=512), _video())
    with pytest.raises(ValueError, match="steps may only grow"):
        check_same_run(base, shorter, "run/checkpoint.pt")


def test_a_run_folder_is_held_by_one_process_and_released_however_it_ends(tmp_path):
    import subprocess
    import sys

    from ifo_kit.runs import RUN_LOCK, hold_run_folder

    probe = ("import sys; from ifo_kit.runs import hold_run_folder, RunFolderBusy\n"
             "try:\n    with hold_run_folder(sys.argv[1]): print('held')\n"
             "except RunFolderBusy as e: print(e)")
    with hold_run_folder(tmp_path):
        with hold_run_folder(tmp_path):          # nested in one process: allowed
            assert (tmp_path / RUN_LOCK).read_text().startswith("pid ")
        other = subprocess.run([sys.executable, "-c", probe, str(tmp_path)],
                               capture_output=True, text=True, timeout=120).stdout
        assert other.startswith(f"run folder {tmp_path} is in use by pid ")
    free = subprocess.run([sys.executable, "-c", probe, str(tmp_path)],
                          capture_output=True, text=True, timeout=120).stdout
    assert free.strip() == "held"
