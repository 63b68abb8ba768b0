"""A run killed with ``kill -9`` and resumed is the uninterrupted run, to every digit.

Each case trains once without a break, and once killed twice (SIGKILL at two points,
while the process is mid-iteration) and resumed by rerunning the same command; the
learning curves, the final evaluation and the progress log must agree exactly (wall
seconds aside). BCO is killed in each of its two fits. A run that a grid worker stops
at the end of its time budget resumes the same way. A second process on a held run
folder is refused.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

pytestmark = pytest.mark.slow

#: (env, method, env steps, iterations after which the two kills fall); 256 env steps an
#: iteration (tests/resume_driver.py)
CASES = [("InvertedPendulum-v5", "proprio", 2048, (2, 5)),
         ("InvertedPendulum-v5", "gaifo", 1536, (2, 4)),
         ("Hopper-v5", "proprio", 2048, (2, 5)),
         ("Hopper-v5", "gaifo", 1536, (2, 4))]
DRIVER = Path(__file__).with_name("resume_driver.py")
#: what differs between two runs of one command: wall-clock timings
TIMING_KEYS = {"loop_seconds", "time/fps", "time/time_elapsed"}


def _command(env_id, method, steps, out):
    """The CLI's ``train`` (its default PPO rollouts)."""
    return [sys.executable, "-m", "ifo_kit", "train", "--env", env_id, "--method", method,
            "--demos", "2", "--steps", str(steps), "--seed", "3", "--eval-episodes", "2",
            "--no-progress", "--out", str(out)]


def _small_run(env_id, method, steps, out):
    """The same run in a process of its own, with rollouts of 256 env steps."""
    return [sys.executable, str(DRIVER), env_id, method, str(steps), str(out)]


def _environment():
    return {**os.environ, "OMP_NUM_THREADS": "1", "IFO_PROFILE": "quick"}


def _rows(out: Path) -> int:
    try:
        return len(pd.read_csv(out / "logs" / "progress.csv"))
    except (FileNotFoundError, pd.errors.EmptyDataError):
        return 0


def _kill_after(command, out: Path, rows: int, timeout: float = 600) -> None:
    """Start ``command``; SIGKILL it once ``progress.csv`` holds ``rows`` rows."""
    process = subprocess.Popen(command, env=_environment(), stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    deadline = time.time() + timeout
    while _rows(out) < rows:
        if process.poll() is not None:
            pytest.fail(f"the run ended before iteration {rows}: make the budget larger")
        if time.time() > deadline:
            process.kill()
            pytest.fail(f"no row {rows} within {timeout} s")
        time.sleep(0.02)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert process.returncode == -signal.SIGKILL


def _finish(command) -> None:
    subprocess.run(command, env=_environment(), check=True, capture_output=True, timeout=900)


def _without_timings(points):
    return [{k: v for k, v in point.items() if k not in TIMING_KEYS} for point in points]


@pytest.mark.parametrize("env_id, method, steps, kills", CASES,
                         ids=[f"{e}-{m}" for e, m, _, _ in CASES])
def test_a_killed_and_resumed_run_is_the_uninterrupted_run(env_id, method, steps, kills,
                                                            tmp_path):
    whole, broken = tmp_path / "uninterrupted", tmp_path / "killed"
    _finish(_small_run(env_id, method, steps, whole))
    for rows in kills:
        _kill_after(_small_run(env_id, method, steps, broken), broken, rows)
    assert not (broken / "result.json").exists()
    _finish(_small_run(env_id, method, steps, broken))

    a = json.loads((whole / "result.json").read_text())
    b = json.loads((broken / "result.json").read_text())
    assert _without_timings(b["learning_curve"]) == _without_timings(a["learning_curve"])
    assert (b["return_mean"], b["return_stderr"], b["iterations"], b["env_steps"]) == \
        (a["return_mean"], a["return_stderr"], a["iterations"], a["env_steps"])
    # every point after a resume measured what it claims: no 0.0 stands for "not measured"
    for point in b["learning_curve"]:
        assert point["learned_return"] is None or point["learned_return"] != 0.0
    log_a = pd.read_csv(whole / "logs" / "progress.csv")
    log_b = pd.read_csv(broken / "logs" / "progress.csv")
    assert list(log_b.columns) == list(log_a.columns)
    columns = [c for c in log_a.columns if c not in TIMING_KEYS]
    pd.testing.assert_frame_equal(log_b[columns], log_a[columns])


def test_a_second_process_on_a_held_run_folder_is_refused(tmp_path):
    out = tmp_path / "run"
    command = _command("InvertedPendulum-v5", "proprio", 20_000, out)
    first = subprocess.Popen(command, env=_environment(), stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 300
        while not (out / "checkpoint.pt").exists():   # the first one is training
            assert first.poll() is None and time.time() < deadline
            time.sleep(0.05)
        second = subprocess.run(command, env=_environment(), capture_output=True, text=True,
                                timeout=300)
        assert second.returncode == 2
        message = second.stderr.strip().splitlines()
        assert len(message) == 1 and message[0].startswith("error: run folder")
        assert f"pid {first.pid}" in message[0]
    finally:
        first.kill()
        first.wait()
    # a killed holder leaves no stale lock: the same command now resumes
    resumed = subprocess.run(command[:-2] + ["--out", str(out), "--finish-early"],
                             env=_environment(), capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr


def _bco_position(out: Path):
    """(round, stage, epoch of the fit in progress or -1) of a BCO run's checkpoint."""
    from ifo_kit.runs import load_checkpoint

    path = out / "checkpoint.pt"
    if not path.exists():
        return None
    position = load_checkpoint(path)["position"]
    return position["round"], position["stage"], (position["fit"] or {}).get("epoch", -1)


def _bco_command(out: Path, alpha: bool):
    options = ["--method-option", "alpha=0.5", "--method-option", "iterations=1"] if alpha \
        else []
    return [*_command("InvertedPendulum-v5", "bco", 1500, out), *options]


@pytest.mark.parametrize("alpha", [False, True], ids=["bco", "bco-alpha"])
def test_a_killed_and_resumed_bco_run_is_the_uninterrupted_run(alpha, tmp_path):
    """Killed mid-way through the exploration's collect, then in the inverse model's fit
    and again in the clone's (for BCO(alpha), in its second round): the same curve, fits
    and score, to every digit; the exploration files go when the run ends."""
    whole, broken = tmp_path / "uninterrupted", tmp_path / "killed"
    _finish(_bco_command(whole, alpha))
    process = subprocess.Popen(_bco_command(broken, alpha), env=_environment(),
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 600
    while not (broken / "exploration_0.progress.pt").exists():   # every 256 steps
        assert process.poll() is None, "the run ended before its collect was saved"
        assert time.time() < deadline, "no collect saved within 600 s"
        time.sleep(0.02)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert not (broken / "checkpoint.pt").exists()    # killed in the collect
    last = 1 if alpha else 0
    for kill, wanted in enumerate([(0, "inverse_dynamics", 1), (last, "policy", 1)]):
        log = tmp_path / f"log{kill}.txt"
        with open(log, "w") as handle:
            process = subprocess.Popen(_bco_command(broken, alpha),
                                       env={**_environment(), "PYTHONUNBUFFERED": "1"},
                                       stdout=handle, stderr=subprocess.DEVNULL)
        deadline = time.time() + 600
        # stages in the order a round goes through them: "explore" < "inverse_dynamics" < "policy"
        while (_bco_position(broken) or (-1, "", -1)) < wanted:
            assert process.poll() is None, f"the run ended before {wanted}"
            assert time.time() < deadline, f"no checkpoint at {wanted} within 600 s"
            time.sleep(0.02)
        os.kill(process.pid, signal.SIGKILL)
        process.wait()
        assert not (broken / "result.json").exists()
        assert (broken / "exploration_0.npz").exists()
        assert not list(broken.glob("exploration_0.part*"))   # the whole file replaced them
        if kill == 0:
            assert "resuming the collect from" in log.read_text()
    from ifo_kit.runs import load_checkpoint

    # what the grid's worker prices a resumed BCO run by (grid_queue.resumed_fraction)
    assert load_checkpoint(broken / "checkpoint.pt")["wall_seconds"] > 0
    last_run = subprocess.run(_bco_command(broken, alpha), env=_environment(), check=True,
                              capture_output=True, text=True, timeout=900)
    assert f"at round {last + 1}, policy epoch" in last_run.stdout   # resumed, not redone
    a = json.loads((whole / "result.json").read_text())
    b = json.loads((broken / "result.json").read_text())
    assert _without_timings(b["learning_curve"]) == _without_timings(a["learning_curve"])
    assert len(a["learning_curve"]) == last + 1
    assert (b["return_mean"], b["return_stderr"], b["env_steps"]) == \
        (a["return_mean"], a["return_stderr"], a["env_steps"])
    assert not list(broken.glob("exploration_*.npz"))
    assert not list(broken.glob("*.progress.pt"))
    # a finished folder read again evaluates the saved clone; nothing is collected
    _finish(_bco_command(broken, alpha))
    assert json.loads((broken / "result.json").read_text())["return_mean"] == a["return_mean"]


def test_a_run_the_grid_worker_stops_at_its_time_budget_resumes_as_the_uninterrupted(
        tmp_path, capsys):
    """``grid_queue.work`` with a budget that ends mid-run stops the run in its own
    process (no kill); a worker taking the cell again finishes it as the uninterrupted
    run, to every digit."""
    from ifo_kit.compare import cell_dir
    from ifo_kit.demos import record_demos
    from ifo_kit.experts import load_expert
    from ifo_kit.research.grid_queue import Step, work
    from ifo_kit.results import record_to_row
    from ifo_kit.train import train_imitator

    env_id = "InvertedPendulum-v5"
    demos = record_demos(load_expert(env_id), env_id, 2, seed=100_000, progress=False)

    def train(out):
        return train_imitator(env_id, demos, method="proprio", steps=8192, seed=3,
                              out_dir=out, progress_bar=False, eval_episodes=2,
                              curve_episodes=1, ppo_overrides={"n_steps": 256,
                                                               "batch_size": 64})

    def run(cell, runs_dir, profile):
        return record_to_row(train(cell_dir(runs_dir, *cell)), cell.steps)

    whole = train(tmp_path / "uninterrupted")
    order = (Step((env_id,), ("proprio",), (2,), (3,)),)
    runs, messages = tmp_path / "runs", []
    work(runs, tmp_path / "grid.csv", counted=(), order=order, hours=6 / 3600, run=run,
         hours_of=lambda cell: 100.0, log=messages.append)
    folder = cell_dir(runs, *order[0].cells()[0])
    assert messages[-1].startswith("stopped"), messages
    assert (folder / "checkpoint.pt").exists() and not (folder / "result.json").exists()
    capsys.readouterr()
    work(runs, tmp_path / "grid.csv", counted=(), order=order, run=run, log=messages.append)
    assert "resuming from" in capsys.readouterr().out   # the second worker resumed it
    resumed = json.loads((folder / "result.json").read_text())
    assert _without_timings(resumed["learning_curve"]) == \
        _without_timings(whole["learning_curve"])
    assert (resumed["return_mean"], resumed["env_steps"]) == \
        (whole["return_mean"], whole["env_steps"])
