"""A collect that a kill does not undo: BCO's exploration saved part by part.

BCO's 1M exploration steps take 20-45 minutes to collect, and a run stopped in the middle
used to collect them all again. :class:`CollectProgress` saves the collect every
``every`` steps, in a run folder:

- ``NAME.partJ.npz``: what part J added, the frames stored since the part before
  (F_J, 64, 64) uint8, the index rows (N_J, 4) int64 and the actions (N_J, act_dim)
  float32; about 4 KB a step;
- then ``NAME.progress.pt``: the steps done, the parts that count, the env's state
  (``ifo_kit.env_state``: simulator, time limit, frame history, RNGs), the observation in
  hand, the episode count and the exploration policy's RNG.

A collect resumed from them goes on as the uninterrupted one would, to every digit. A part
written after the last progress file does not count (it is written again). The run's
identity is saved with the progress, so another run's parts are refused.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ifo_kit.methods.frame_stacks import FrameStacksBuilder

#: most steps between two saves of a collect
SAVE_EVERY = 50_000


def save_interval(steps: int) -> int:
    """Steps between saves of a ``steps``-step collect: 8 or more saves, at most
    :data:`SAVE_EVERY` (a minute or two of a 1M-step collect) and at least 256 apart."""
    return min(SAVE_EVERY, max(256, steps // 8))


class CollectProgress:
    """The saved progress of one collect, ``name`` in ``folder``.

    Args:
        folder: the run folder.
        name: the collect's file stem, e.g. "exploration_0".
        key: what the collect is of (plain data: its round, steps and seed); a saved
            progress with another key is refused.
        every: steps between saves (:func:`save_interval`).
        identity: the run's ``runs.run_identity``, checked as a resumed run's checkpoint is
            (``runs.check_same_run``).
    """

    def __init__(self, folder: Path, name: str, key: dict, every: int,
                 identity: dict | None = None):
        if every < 1:
            raise ValueError(f"every must be >= 1, got {every}")
        self.folder, self.name, self.key, self.every = Path(folder), name, key, every
        self.identity = identity
        self._parts, self._frames, self._rows = 0, 0, 0   # what the saved parts hold

    @property
    def path(self) -> Path:
        return self.folder / f"{self.name}.progress.pt"

    def _part(self, number: int) -> Path:
        return self.folder / f"{self.name}.part{number}.npz"

    def due(self, steps_done: int, steps: int) -> bool:
        """Whether to save after ``steps_done`` of ``steps`` (never after the last)."""
        return steps_done % self.every == 0 and steps_done < steps

    def save(self, steps_done: int, builder: FrameStacksBuilder, actions: list, state: dict
             ) -> None:
        """Save the part since the last save, then the progress that names it.

        Args:
            steps_done: stacks (and actions) collected so far.
            builder: the collect's frame store.
            actions: the (act_dim,) actions collected so far.
            state: the collect's loop state: {"episode", "obs", "env", "policy"}.
        """
        from ifo_kit.files import atomic_write
        from ifo_kit.runs import save_checkpoint

        frames, rows = builder.counts
        if rows != steps_done or len(actions) != steps_done:
            raise ValueError(f"{steps_done} steps done, but the builder holds {rows} stacks "
                             f"and {len(actions)} actions")
        part = {"frames": builder.frames_between(self._frames, frames),
                "index": builder.index_between(self._rows, rows),
                "actions": np.stack(actions[self._rows:rows])}

        def write(tmp: Path) -> None:
            with open(tmp, "wb") as handle:
                np.savez(handle, **part)
        atomic_write(self._part(self._parts), write)
        save_checkpoint(self.path, {"key": self.key, "steps": steps_done,
                                    "identity": self.identity,
                                    "parts": self._parts + 1, "frames": frames,
                                    "episode_start": builder.episode_start, **state})
        self._parts, self._frames, self._rows = self._parts + 1, frames, rows

    def load(self) -> dict | None:
        """The saved collect, or None if there is none.

        Returns:
            {"steps", "builder" (a :class:`FrameStacksBuilder` as it was), "actions" (list
            of (act_dim,) float32), "episode", "obs", "env", "policy"}.

        Raises:
            ValueError: the progress is of another collect, or a part it names is
                missing or does not add up.
        """
        from ifo_kit.env_state import from_plain
        from ifo_kit.runs import check_same_run, load_checkpoint

        if not self.path.exists():
            return None
        saved = load_checkpoint(self.path, required=("key", "steps", "parts"))
        if self.identity is not None:
            check_same_run(saved.get("identity") or {}, self.identity, self.path)
        if saved["key"] != self.key:
            raise ValueError(f"{self.path} is of another collect ({saved['key']}, not "
                             f"{self.key}): delete it and its parts to collect afresh")
        builder, actions = FrameStacksBuilder(), []
        for number in range(saved["parts"]):   # one part in memory at a time
            if not self._part(number).exists():
                raise ValueError(f"{self._part(number)} is missing, and {self.path} needs "
                                 "it: delete the progress file to collect afresh")
            with np.load(self._part(number)) as part:
                builder.extend(part["frames"], part["index"])
                actions.extend(part["actions"])
        frames, rows = builder.counts
        if frames != saved["frames"] or {rows, len(actions)} != {saved["steps"]}:
            raise ValueError(f"the parts of {self.path} hold {frames} frames, {rows} stacks "
                             f"and {len(actions)} actions; it names {saved['frames']} frames "
                             f"and {saved['steps']} steps: delete it and its parts to collect "
                             "afresh")
        builder.continue_episode(saved["episode_start"])
        self._parts, self._frames, self._rows = saved["parts"], frames, rows
        return {"steps": saved["steps"], "builder": builder, "actions": actions,
                "episode": saved["episode"], "obs": from_plain(saved["obs"]),
                "env": saved["env"], "policy": saved["policy"]}

    def clear(self) -> None:
        """Delete the progress and every part (once the whole collect is saved)."""
        self.path.unlink(missing_ok=True)
        for path in self.folder.glob(f"{self.name}.part*.npz"):
            path.unlink()
        self._parts, self._frames, self._rows = 0, 0, 0
