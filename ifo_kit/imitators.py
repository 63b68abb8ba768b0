"""Shipped imitators: policies the kit's method learned from video, to watch and evaluate.

An imitator is stored like an expert (``policy.zip``, ``obs_norm.npz``, ``meta.json``, see
:mod:`ifo_kit.experts`) under ``ifo_kit/imitators/<env id>/``, and its ``meta.json`` says how
it was made: the method, the variant of D, the demos, the seed, the env steps, its score
and the command that reproduces it. Imitators are *not* experts: nothing records demos from
them, and they never enter the reference returns.

    imitator = load_imitator("Hopper-v5")     # .predict(raw_obs) like an expert
    imitator.meta["normalized_score"]
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

IMITATOR_DIR = Path(__file__).parent / "imitators"

#: what an imitator's meta.json must say (besides what the run's own meta holds)
META_KEYS = ("env_id", "method", "variant", "n_demos", "seed", "env_steps",
             "normalized_score", "normalized_score_stderr", "return_mean", "eval_episodes",
             "command")


def shipped_imitators() -> list[str]:
    """The env ids with a shipped imitator."""
    return sorted(p.parent.name for p in IMITATOR_DIR.glob("*/policy.zip"))


def load_imitator(env_id: str):
    """The shipped imitator of ``env_id`` (an :class:`ifo_kit.experts.Expert`).

    Raises:
        FileNotFoundError: no imitator is shipped for ``env_id``; the message lists those
            that are.
    """
    from ifo_kit.experts import load_expert

    path = IMITATOR_DIR / env_id
    if not (path / "policy.zip").exists():
        raise FileNotFoundError(f"no imitator shipped for {env_id!r} (shipped: "
                                f"{', '.join(shipped_imitators()) or 'none'}); train one with "
                                "`python -m ifo_kit train` and load its policy/ folder with "
                                "load_expert(run_dir / 'policy')")
    return load_expert(path)


def install_imitator(run_dir: str | os.PathLike, command: str,
                     destination: str | os.PathLike = IMITATOR_DIR, note: str = "") -> Path:
    """Copy a finished run's policy into ``destination/<env id>/`` with its provenance.

    Args:
        run_dir: a ``python -m ifo_kit train`` folder with ``result.json`` and ``policy/``.
        command: the command line that made the run (written into meta.json).
        note: how the run was chosen, e.g. "the best seed of its arm" (selection matters:
            a best-of-n run overstates what one run of the method scores).
    Returns:
        the imitator's folder.
    Raises:
        ValueError: the run is not finished (no result.json or no policy).
    """
    from ifo_kit.results import variant_of
    from ifo_kit.runs import atomic_write, atomic_write_json

    run_dir = Path(run_dir)
    if not (run_dir / "result.json").exists() or not (run_dir / "policy" / "policy.zip").exists():
        raise ValueError(f"{run_dir} is not a finished run (needs result.json and policy/)")
    record = json.loads((run_dir / "result.json").read_text())
    target = Path(destination) / record["env_id"]
    target.mkdir(parents=True, exist_ok=True)
    for name in ("policy.zip", "obs_norm.npz"):
        source = run_dir / "policy" / name
        atomic_write(target / name, lambda tmp, source=source: shutil.copyfile(source, tmp))
    meta = {key: record.get(key) for key in META_KEYS if key in record}
    meta.update(variant=variant_of(record), command=command, expert=record.get("expert", ""),
                note=("an imitator: learned from the expert's video alone, not an expert. "
                      + note).strip())
    atomic_write_json(target / "meta.json", meta)
    return target
