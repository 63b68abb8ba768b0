"""A small run of the kit in its own process, for tests that kill it with SIGKILL.

``python tests/resume_driver.py ENV METHOD STEPS OUT``: two demos from the shipped expert,
seed 3, PPO rollouts of 256 env steps (so a few thousand steps make several iterations),
two evaluation episodes; rerunning the same command resumes ``OUT``.
"""

import sys

from ifo_kit.demos import record_demos
from ifo_kit.experts import load_expert
from ifo_kit.train import train_imitator

if __name__ == "__main__":
    env_id, method, steps, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
    demos = record_demos(load_expert(env_id), env_id, 2, seed=100_000, progress=False)
    train_imitator(env_id, demos, method=method, steps=steps, seed=3, out_dir=out,
                   progress_bar=False, eval_episodes=2, curve_episodes=1,
                   ppo_overrides={"n_steps": 256, "batch_size": 64})
