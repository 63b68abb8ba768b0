"""Bad command-line input: one line on stderr, exit code 2, nothing left behind."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ifo_kit.cli import main

IP = "InvertedPendulum-v5"


def _fails_with(capsys, argv, *phrases) -> str:
    """Run ``main(argv)``; assert exit code 2 and one ``error:`` line naming ``phrases``."""
    code = main(argv)
    captured = capsys.readouterr()
    assert code == 2, (argv, captured)
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), captured.err
    assert "Traceback" not in captured.err + captured.out
    for phrase in phrases:
        assert phrase in lines[0], (phrase, lines[0])
    return lines[0]


@pytest.mark.parametrize("argv, phrases", [
    (["train", "--env", "Hopper-v9"], ["'Hopper-v9' is not a registered gymnasium env id",
                                       "did you mean 'Hopper-v5'?"]),
    (["train", "--env", IP, "--demos", "0"], ["--demos", "positive integer", "'0'"]),
    (["train", "--env", IP, "--demos", "-1"], ["--demos", "positive integer", "'-1'"]),
    (["train", "--env", IP, "--steps", "0"], ["--steps", "positive integer"]),
    (["train", "--env", IP, "--seed", "-5"], ["--seed", "integer >= 0", "'-5'"]),
    (["train", "--env", IP, "--method", "ppo"], ["--method", "invalid choice"]),
    (["train", "--env", IP, "--disc-option", "shift=4"], ["--disc-option", "random_shift"]),
    (["train", "--env", IP, "--disc-option", "spectral_norm=maybe"], ["not a valid bool"]),
    (["compare", "--env", "Hopper-v9"], ["did you mean 'Hopper-v5'?"]),
    (["compare", "--seeds", "5-2"], ["--seeds", "empty seed range '5-2'"]),
    (["compare", "--seeds", "0-1-2"], ["--seeds", "bad seed '0-1-2'"]),
    (["sweep", "--seeds", "5-2"], ["--seeds", "empty seed range '5-2'"]),
    (["sweep", "--seeds", "0-1-2"], ["--seeds", "bad seed '0-1-2'"]),
    (["sweep", "--demos", "0"], ["--demos", "positive integer"]),
    (["bench", "throughput", "--env", IP, "Hopper-v5"], ["one domain"]),
    ([], ["COMMAND"]),
])
def test_bad_input_is_one_line_and_exit_code_2(capsys, tmp_path, argv, phrases):
    out = tmp_path / "run"
    if argv and argv[0] == "train":
        argv = argv + ["--out", str(out)]
    elif argv and argv[0] in ("compare", "sweep"):
        argv = argv + ["--out", str(out)]
    _fails_with(capsys, argv, *phrases)
    assert not out.exists(), "bad input must not leave a run folder behind"


def test_unknown_id_does_not_suggest_training_an_expert(capsys, tmp_path):
    line = _fails_with(capsys, ["train", "--env", "Hopper-v9", "--out", str(tmp_path / "r")])
    assert "expert" not in line


def test_expert_on_an_env_the_kit_cannot_imitate_says_what_is_supported(capsys, tmp_path):
    out = tmp_path / "expert"
    _fails_with(capsys, ["expert", "--env", "CartPole-v1", "--out", str(out)],
                "'CartPole-v1'", "cannot render it", "MuJoCo", "MountainCarContinuous-v0")
    _fails_with(capsys, ["expert", "--env", "MountainCar-v0", "--out", str(out)],
                "discrete actions")
    assert not out.exists()


def test_steps_zero_is_refused_before_any_demo_is_recorded(capsys, tmp_path, monkeypatch):
    import ifo_kit.demos

    def record_demos(*args, **kwargs):
        raise AssertionError("demos were recorded for a run that cannot start")

    monkeypatch.setattr(ifo_kit.demos, "record_demos", record_demos)
    _fails_with(capsys, ["train", "--env", IP, "--steps", "0", "--out", str(tmp_path / "r")],
                "--steps")


def test_out_that_is_a_file(capsys, tmp_path):
    file = tmp_path / "notes.txt"
    file.write_text("x")
    _fails_with(capsys, ["train", "--env", IP, "--out", str(file)], "is a file, not a folder")
    _fails_with(capsys, ["compare", "--out", str(file / "sub")], "a file")
    _fails_with(capsys, ["compare", "--results", str(tmp_path)], "is a folder")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_out_in_a_read_only_folder(capsys, tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        _fails_with(capsys, ["train", "--env", IP, "--out", str(locked)], "not writable")
        _fails_with(capsys, ["sweep", "--out", str(locked / "new")], "not writable")
        assert list(locked.iterdir()) == []
    finally:
        locked.chmod(0o755)


def test_library_errors_for_users_are_one_line(capsys, tmp_path):
    out = tmp_path / "run"
    base = ["train", "--env", IP, "--out", str(out), "--steps", "64"]
    _fails_with(capsys, base + ["--demo-file", str(tmp_path)], "is a directory")
    _fails_with(capsys, base + ["--demo-file", str(tmp_path / "none.npz")], "does not exist")
    damaged = tmp_path / "damaged.npz"
    damaged.write_bytes(b"PK\x03\x04" + b"\x00" * 40)
    _fails_with(capsys, base + ["--demo-file", str(damaged)], str(damaged), "corrupt")
    _fails_with(capsys, ["train", "--env", "Swimmer-v5", "--out", str(out)],
                "no expert at 'Swimmer-v5'", "python -m ifo_kit expert --env Swimmer-v5")
    assert not out.exists()


def test_debug_shows_the_traceback(tmp_path):
    argv = ["train", "--env", IP, "--out", str(tmp_path / "r"), "--demo-file", str(tmp_path)]
    with pytest.raises(IsADirectoryError):
        main(["--debug", *argv])
    with pytest.raises(IsADirectoryError):
        main([*argv, "--debug"])  # after the command too


def test_unexpected_errors_still_show_their_traceback(monkeypatch):
    import ifo_kit.cli.experts as cli

    def broken(args):
        raise RuntimeError("a bug, not bad input")

    monkeypatch.setattr(cli, "_cmd_references", broken)
    with pytest.raises(RuntimeError, match="a bug"):
        main(["references", "--env", IP])


@pytest.mark.parametrize("argv, phrase", [
    (["train", "--env", "Hopper-v9", "--out", "{tmp}/r"], "did you mean 'Hopper-v5'?"),
    (["sweep", "--seeds", "5-2", "--out", "{tmp}/r"], "empty seed range"),
])
@pytest.mark.slow
def test_as_a_subprocess(tmp_path, argv, phrase):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).parents[1]))
    done = subprocess.run([sys.executable, "-m", "ifo_kit", *argv], capture_output=True,
                          text=True, env=env, timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().startswith("error: ") and phrase in done.stderr
    assert "Traceback" not in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "r").exists()


def test_no_progress_hides_the_demo_recording_bar(capsys):
    from ifo_kit.cli import build_parser
    from ifo_kit.cli.train import _train_demos

    argv = ["train", "--env", IP, "--demos", "1", "--out", "unused", "--demo-seed", "3"]
    shown = _train_demos(build_parser().parse_args(argv))
    assert "recording InvertedPendulum-v5" in capsys.readouterr().err
    hidden = _train_demos(build_parser().parse_args(argv + ["--no-progress"]))
    assert capsys.readouterr().err == ""
    np.testing.assert_array_equal(shown.videos[0], hidden.videos[0])


def test_a_missing_render_backend_is_reported_with_what_to_install(capsys, monkeypatch):
    import ifo_kit.cli.experts as cli
    from ifo_kit._gl import ensure_backend_works

    def no_gl(args):
        raise ensure_backend_works(RuntimeError("no EGL display"))

    monkeypatch.setattr(cli, "_cmd_references", no_gl)
    assert main(["references", "--env", IP]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: MuJoCo could not create an OpenGL context")
    assert "apt-get install" in err and "Traceback" not in err
