"""Frame stacks kept as their distinct frames: BCO's exploration data at 1M env steps.

Consecutive stacks of one episode share three of their four frames (``envs``: transition
t's stack is (o_{t-2}, o_{t-1}, o_t, o_{t+1})). :class:`FrameStacks` keeps each distinct
frame once, (F, 64, 64) uint8, with an (N, 4) index into them, and gives back exactly the
(N, 4, 64, 64) array it stands for when indexed: about 4 KB a transition instead of 16 KB,
so 1M exploration steps hold 4 GB, not 16 (and the stacked copy made at the end no more).

:class:`FrameStacksBuilder` finds the shared frames by their bytes, within an episode, so
the stacks it gives back are the ones recorded, whatever padding or stride made them.
"""

from __future__ import annotations

from array import array

import numpy as np


class FrameStacks:
    """(N, 4, H, W) uint8 stacks as ``frames`` (F, H, W) uint8 and ``index`` (N, 4) int64:
    ``stacks[key]`` is ``frames[index[key]]`` for an int, a slice or an index array, as
    the stacked array would give it; ``np.asarray(stacks)`` builds the whole array."""

    def __init__(self, frames: np.ndarray, index: np.ndarray):
        frames, index = np.asarray(frames), np.asarray(index, dtype=np.int64)
        if frames.ndim != 3 or index.ndim != 2:
            raise ValueError(f"need frames (F, H, W) and index (N, 4); got shapes "
                             f"{frames.shape} and {index.shape}")
        if index.size and not 0 <= index.min() <= index.max() < len(frames):
            raise ValueError(f"index points outside the {len(frames)} frames")
        self.frames, self.index = frames, index

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, key) -> np.ndarray:
        return self.frames[self.index[key]]

    def __array__(self, dtype=None, copy=None) -> np.ndarray:
        stacks = self.frames[self.index]
        return stacks if dtype is None else stacks.astype(dtype)

    @property
    def shape(self) -> tuple[int, ...]:
        return (len(self.index), self.index.shape[1], *self.frames.shape[1:])

    @property
    def nbytes(self) -> int:
        return self.frames.nbytes + self.index.nbytes

    def concatenate(self, other: "FrameStacks") -> "FrameStacks":
        """These stacks, then ``other``'s (as ``np.concatenate`` of the two arrays)."""
        return FrameStacks(np.concatenate([self.frames, other.frames]),
                           np.concatenate([self.index, other.index + len(self.frames)]))


class FrameStacksBuilder:
    """Collects stacks one at a time (:meth:`add`), keeping each distinct frame of an
    episode once; :meth:`new_episode` at every reset, :meth:`build` at the end."""

    def __init__(self, block: int = 16_384):
        self._block = block
        self._blocks: list[np.ndarray] = []
        self._frames = 0          # frames stored so far
        self._rows = array("q")   # the index, row after row
        self._episode: dict[bytes, int] = {}   # this episode's frames -> their numbers
        self._episode_start = 0   # the number of this episode's first frame
        self._width = 0

    def extend(self, frames: np.ndarray, index: np.ndarray) -> None:
        """Append stored ``frames`` (F, H, W) and their ``index`` rows (N, width) as they
        were saved (numbered after the frames already here; nothing is looked up)."""
        if len(index) and self._rows and index.shape[1] != self._width:
            raise ValueError(f"every stack needs {self._width} frames, got {index.shape[1]}")
        for frame in frames:
            self._store(frame)
        self._rows.extend(np.asarray(index, dtype=np.int64).reshape(-1).tolist())
        if len(index):
            self._width = index.shape[1]

    def continue_episode(self, episode_start: int) -> None:
        """Go on with the episode whose first frame is number ``episode_start``: its frames
        are looked up again, each distinct, as :meth:`add` kept them."""
        self._episode = {frame.tobytes(): number for number, frame in
                         enumerate(self.frames_between(episode_start, self._frames),
                                   start=episode_start)}
        self._episode_start = episode_start

    @property
    def counts(self) -> tuple[int, int]:
        """(frames stored, stacks added) so far."""
        return self._frames, len(self._rows) // max(self._width, 1)

    @property
    def episode_start(self) -> int:
        """The number of the episode in progress' first frame."""
        return self._episode_start

    def frames_between(self, start: int, stop: int) -> np.ndarray:
        """A copy of stored frames ``start`` .. ``stop - 1``, (stop - start, H, W)."""
        shape = self._blocks[0].shape[1:] if self._blocks else (0, 0)
        out = np.empty((max(stop - start, 0), *shape), np.uint8)
        number = start
        while number < stop:   # block by block
            block, offset = divmod(number, self._block)
            count = min(self._block - offset, stop - number)
            out[number - start:number - start + count] = \
                self._blocks[block][offset:offset + count]
            number += count
        return out

    def index_between(self, start: int, stop: int) -> np.ndarray:
        """Rows ``start`` .. ``stop - 1`` of the index, (stop - start, width) int64."""
        rows = np.frombuffer(self._rows, dtype=np.int64).reshape(-1, max(self._width, 1))
        return rows[start:stop].copy()

    def new_episode(self) -> None:
        """Frames of the next episode are not looked up among this one's."""
        self._episode.clear()
        self._episode_start = self._frames

    def add(self, stack: np.ndarray) -> None:
        """Append one (4, H, W) uint8 stack."""
        if self._rows and len(stack) != self._width:
            raise ValueError(f"every stack needs {self._width} frames, got {len(stack)}")
        self._width = len(stack)
        for frame in stack:
            key = frame.tobytes()
            number = self._episode.get(key)
            if number is None:
                number = self._episode[key] = self._store(frame)
            self._rows.append(number)

    def _store(self, frame: np.ndarray) -> int:
        offset = self._frames % self._block
        if offset == 0:
            self._blocks.append(np.empty((self._block, *frame.shape), dtype=frame.dtype))
        self._blocks[-1][offset] = frame
        self._frames += 1
        return self._frames - 1

    def build(self) -> FrameStacks:
        """The stacks added so far; the builder is emptied (its blocks are copied into
        one array and let go one at a time)."""
        if not self._rows:
            raise ValueError("no stack was added")
        frames = np.empty((self._frames, *self._blocks[0].shape[1:]), self._blocks[0].dtype)
        for k in range(len(self._blocks)):
            start = k * self._block
            block = self._blocks[k]
            frames[start:start + self._block] = block[:min(self._block, self._frames - start)]
            self._blocks[k] = None
        index = np.frombuffer(self._rows, dtype=np.int64).reshape(-1, self._width).copy()
        self._blocks, self._rows, self._frames = [], array("q"), 0
        self._episode.clear()
        self._episode_start = 0
        return FrameStacks(frames, index)
