"""Benchmarks that print the kit beside its baseline, as a ratio, from one run."""

from __future__ import annotations

import time

import numpy as np

from ifo_kit.domains import PAPER_DOMAINS

def _frames_per_second(env, n_frames: int) -> float:
    """Step with random actions and render after every step; frames (steps) per second."""
    start = time.perf_counter()
    for _ in range(n_frames):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
        env.render()
    return n_frames / (time.perf_counter() - start)


def _gym_capture(env_id: str, n_frames: int, seed: int = 0):
    """gymnasium's own ``render()``: the baseline."""
    import gymnasium as gym

    from ifo_kit.rendering import rgb_to_gray

    kwargs = {"render_mode": "rgb_array"}
    if not env_id.startswith("MountainCar"):
        kwargs.update(width=64, height=64)  # MountainCar's pygame renderer is 600x400
    env = gym.make(env_id, **kwargs)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    frame = rgb_to_gray(env.render())  # the reset state; context creation is not timed
    fps = _frames_per_second(env, n_frames)
    env.close()
    return fps, frame


def _kit_capture(env_id: str, n_frames: int, seed: int = 0):
    from ifo_kit.envs import make_env

    env = make_env(env_id, seed=seed)
    frame = env.render()  # the reset state, as for gymnasium above
    fps = _frames_per_second(env, n_frames)
    env.close()
    return fps, frame


def bench_capture(domains=PAPER_DOMAINS, gym_frames: int = 60, kit_frames: int = 3000,
                  seed: int = 0, print_table: bool = True) -> list[dict]:
    """Step + render of one 64x64 frame, frames/s, one process: gymnasium vs the kit.

    Returns one row per domain with both rates, their ratio and each one's frame of the
    same reset state (``reset(seed)``), for a side-by-side look.
    """
    rows = []
    for env_id in domains:
        gym_fps, gym_frame = _gym_capture(env_id, gym_frames, seed)
        kit_fps, kit_frame = _kit_capture(env_id, kit_frames, seed)
        rows.append({"env_id": env_id, "gym_fps": gym_fps, "kit_fps": kit_fps,
                     "ratio": kit_fps / gym_fps, "gym_frame": gym_frame,
                     "kit_frame": kit_frame})
    if print_table:
        print(format_capture_table(rows))
    return rows


def format_capture_table(rows) -> str:
    lines = [f"{'domain':28s} {'gymnasium fps':>14s} {'ifo-kit fps':>12s} {'ratio':>8s}"]
    for r in rows:
        lines.append(f"{r['env_id']:28s} {r['gym_fps']:14.0f} {r['kit_fps']:12.0f} "
                     f"{r['ratio']:7.0f}x")
    return "\n".join(lines)


def capture_comparison_figure(rows):
    """Gymnasium's render (top) beside the kit's (bottom), per domain, at 64x64 gray."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(rows), figsize=(1.8 * len(rows), 4), squeeze=False)
    for col, r in enumerate(rows):
        for row, (key, label) in enumerate((("gym_frame", "gymnasium"), ("kit_frame", "ifo-kit"))):
            frame = r[key]
            if frame.shape != (64, 64):  # MountainCar's 600x400: show it downsampled
                from PIL import Image

                frame = np.asarray(Image.fromarray(frame).resize((64, 64)))
            ax = axes[row, col]
            ax.imshow(frame, cmap="gray", vmin=0, vmax=255, interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            if row == 0:
                ax.set_title(r["env_id"].replace("-v", "\n-v"), fontsize=8)
            if col == 0:
                ax.set_ylabel(label)
    fig.tight_layout()
    return fig


def _plain_ppo_steps_per_second(env_id: str, steps: int, seed: int) -> float:
    """SB3 PPO on the true reward, the imitator's hyperparameters and obs normalisation."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from ifo_kit.domains import get_spec
    from ifo_kit.envs import make_env
    from ifo_kit.experts import policy_kwargs_for
    from ifo_kit.train import ImitationConfig
    from ifo_kit.methods.runner import imitation_ppo_kwargs

    kwargs = imitation_ppo_kwargs(ImitationConfig(env_id=env_id))
    venv = DummyVecEnv([lambda: Monitor(make_env(env_id))])
    venv.seed(seed)
    venv = VecNormalize(venv, norm_obs=True, norm_reward=False, gamma=kwargs["gamma"])
    model = PPO("MlpPolicy", venv, seed=seed, device="cpu",
                policy_kwargs=policy_kwargs_for(get_spec(env_id)), **kwargs)
    start = time.perf_counter()
    model.learn(steps)
    return model.num_timesteps / (time.perf_counter() - start)


def bench_throughput(env_id: str = "Hopper-v5", steps: int = 8192, seed: int = 0,
                     disc_epochs=(0.25,), n_demos: int = 2, print_table: bool = True):
    """Env steps/s of the whole imitation loop (capture + D + PPO + checkpoints) against
    plain SB3 PPO on the true reward, same hyperparameters, same env, one run each.

    Demos come from the shipped expert. Returns one row per discriminator schedule.
    """
    import tempfile

    import torch

    from ifo_kit.demos import record_demos
    from ifo_kit.discriminator import DiscriminatorConfig
    from ifo_kit.experts import load_expert
    from ifo_kit.train import train_imitator

    torch.set_num_threads(1)
    demos = record_demos(load_expert(env_id), env_id, n_demos, seed=seed, progress=False)
    plain = _plain_ppo_steps_per_second(env_id, steps, seed)
    rows = []
    for epochs in disc_epochs:
        with tempfile.TemporaryDirectory() as out:
            record = train_imitator(env_id, demos, steps=steps, seed=seed, out_dir=out,
                                    progress_bar=False, eval_episodes=1, curve_points=1,
                                    curve_episodes=1,
                                    disc=DiscriminatorConfig(epochs_per_iteration=epochs))
        t = record["timings"]
        loop_seconds = t["learn"] - t["curve_eval"]
        rows.append({"env_id": env_id, "disc_epochs": epochs, "steps": record["env_steps"],
                     "plain_ppo_sps": plain, "loop_sps": record["env_steps"] / loop_seconds,
                     "ratio": record["env_steps"] / loop_seconds / plain,
                     "disc_share": (t["disc_update"] + t["disc_reward"]) / loop_seconds})
    if print_table:
        print(f"{'domain':12s} {'D epochs/iter':>13s} {'plain PPO sps':>14s} "
              f"{'ifo-kit loop sps':>16s} {'ratio':>6s} {'D share':>8s}")
        for r in rows:
            print(f"{r['env_id']:12s} {r['disc_epochs']:13.2f} {r['plain_ppo_sps']:14.0f} "
                  f"{r['loop_sps']:16.0f} {r['ratio']:6.2f} {r['disc_share']:7.0%}")
    return rows


def bench_methods(env_id: str = "Hopper-v5", methods=("proprio", "gaifo", "tcn", "bco"),
                  steps: int = 8192, seed: int = 0, n_demos: int = 2, budget: int = 1_000_000,
                  print_table: bool = True):
    """Env steps/s of each method's training on one domain, beside the paper's method
    (a ratio from one process, one run each), and the wall-clock hours one run of
    ``budget`` env steps would take at that rate: the cost plan of a full-budget grid.

    Each method runs ``steps`` env steps (at least one iteration of its PPO) with one
    evaluation episode; its rate counts the loop only (training, capture, the reward
    model, checkpoints), not the learning-curve evaluations. Demos come from the shipped
    expert. Returns one row per method.
    """
    import tempfile

    import torch

    from ifo_kit.demos import record_demos
    from ifo_kit.experts import load_expert
    from ifo_kit.train import train_imitator

    torch.set_num_threads(1)
    demos = record_demos(load_expert(env_id), env_id, n_demos, seed=seed, progress=False)
    rows = []
    for method in methods:
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            record = train_imitator(env_id, demos, method=method, steps=steps, seed=seed,
                                    out_dir=out, progress_bar=False, eval_episodes=1,
                                    curve_points=1, curve_episodes=1)
            seconds = time.perf_counter() - start
        t = record.get("timings", {})
        loop = t["learn"] - t["curve_eval"] if "learn" in t else seconds
        rate = record["env_steps"] / loop
        rows.append({"env_id": env_id, "method": method, "steps": record["env_steps"],
                     "sps": rate, "budget_hours": budget / rate / 3600})
    base = next((r["sps"] for r in rows if r["method"] == "proprio"), rows[0]["sps"])
    for row in rows:
        row["slowdown"] = base / row["sps"]
    if print_table:
        print(f"{'domain':12s} {'method':8s} {'env steps':>9s} {'steps/s':>8s} "
              f"{'x proprio':>9s} {f'h per {budget:,}':>14s}")
        for r in rows:
            print(f"{r['env_id']:12s} {r['method']:8s} {r['steps']:9d} {r['sps']:8.0f} "
                  f"{r['slowdown']:9.2f} {r['budget_hours']:14.2f}")
    return rows


def steps_to_threshold(curve: list[dict], threshold: float):
    """(env_steps, loop_seconds) of the first curve point at or above ``threshold``, or
    (None, None) if it never got there."""
    for point in curve:
        if point["normalized_return"] >= threshold:
            return point["env_steps"], point["loop_seconds"]
    return None, None


LEARNING_VARIANTS = {"proprio": {}, "random-video": {"control": "random-video"},
                     "constant-reward": {"control": "constant-reward"}}


def bench_learning(env_id: str = "InvertedPendulum-v5", seeds=(0, 1, 2, 3, 4),
                   steps: int = 100_000, n_demos: int = 5, threshold: float = 0.95,
                   variants=tuple(LEARNING_VARIANTS), out_dir: str = "runs/bench_learning",
                   print_table: bool = True) -> list[dict]:
    """Env steps and wall-clock until the deterministic policy first scores ``threshold``.

    Runs the method and the survival-bias controls for every seed, each stopped at the
    threshold (or at ``steps``). A finished run's ``result.json`` is reused, so an
    interrupted benchmark picks up where it stopped. Demos: ``n_demos`` episodes of the
    shipped expert, seeds 100000+.
    """
    import json
    from pathlib import Path

    import torch

    from ifo_kit.demos import record_demos
    from ifo_kit.experts import load_expert
    from ifo_kit.train import train_imitator

    torch.set_num_threads(1)
    demos = record_demos(load_expert(env_id), env_id, n_demos, seed=100_000, progress=False)
    rows = []
    for variant in variants:
        for seed in seeds:
            run_dir = Path(out_dir) / env_id / f"{variant}_seed{seed}"
            result_path = run_dir / "result.json"
            if result_path.exists():
                record = json.loads(result_path.read_text())
            else:
                record = train_imitator(env_id, demos, steps=steps, seed=seed, out_dir=run_dir,
                                        progress_bar=False, curve_points=60, curve_episodes=3,
                                        stop_at_normalized_return=threshold,
                                        **LEARNING_VARIANTS[variant])
            env_steps, seconds = steps_to_threshold(record["learning_curve"], threshold)
            rows.append({"variant": variant, "seed": seed, "steps_to_threshold": env_steps,
                         "seconds_to_threshold": seconds,
                         "final_score": record["normalized_score"],
                         "final_stderr": record["normalized_score_stderr"],
                         "eval_episodes": record["eval_episodes"]})
    if print_table:
        print(format_learning_table(rows, env_id, threshold, steps))
    return rows


def format_learning_table(rows, env_id, threshold, steps) -> str:
    lines = [f"{env_id}: env steps (and loop seconds) until the deterministic policy first "
             f"scores >= {threshold}; '-' = not within {steps} steps",
             f"{'variant':16s} {'seed':>4s} {'steps':>8s} {'seconds':>8s} {'final score':>14s}"]
    for r in rows:
        reached = r["steps_to_threshold"] is not None
        lines.append(f"{r['variant']:16s} {r['seed']:4d} "
                     f"{r['steps_to_threshold'] if reached else '-':>8} "
                     f"{r['seconds_to_threshold'] if reached else '-':>8} "
                     f"{r['final_score']:8.3f} ± {r['final_stderr']:.3f}")
    for variant in dict.fromkeys(r["variant"] for r in rows):
        reached = [r["steps_to_threshold"] if r["steps_to_threshold"] is not None else np.inf
                   for r in rows if r["variant"] == variant]
        seconds = [r["seconds_to_threshold"] if r["seconds_to_threshold"] is not None
                   else np.inf for r in rows if r["variant"] == variant]
        lines.append(f"median {variant:16s} steps {np.median(reached):>9} seconds "
                     f"{np.median(seconds):>7}   worst seed steps {max(reached)}")
    return "\n".join(lines)
