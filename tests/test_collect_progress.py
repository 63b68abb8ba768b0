"""BCO's collect saved part by part: a stopped collect resumed is the uninterrupted one."""

import numpy as np
import pytest

from ifo_kit.methods.bco import BCOOptions, collect, exploration_policy
from ifo_kit.methods.collect_progress import CollectProgress, save_interval
from ifo_kit.methods.frame_stacks import FrameStacksBuilder

ENV = "InvertedPendulum-v5"


class Stopped(Exception):
    """Stands for a kill between two saves."""


def _stacks(rng, n, pool):
    """``n`` (4, 8, 8) stacks drawn from ``pool`` distinct frames (so frames repeat)."""
    frames = rng.integers(0, 255, size=(pool, 8, 8), dtype=np.uint8)
    return frames[rng.integers(0, pool, size=(n, 4))]


def test_a_builder_resumed_from_its_saved_frames_goes_on_as_the_original():
    rng = np.random.default_rng(0)
    stacks = _stacks(rng, 60, 12)
    whole, first = FrameStacksBuilder(block=7), FrameStacksBuilder(block=7)
    for t, stack in enumerate(stacks):
        for builder in (whole, first) if t < 25 else (whole,):
            builder.add(stack)
            if t in (9, 30):
                builder.new_episode()
    frames, rows = first.counts
    assert rows == 25 and frames <= 12 * 2     # frames shared within an episode
    resumed = FrameStacksBuilder(block=7)
    resumed.extend(first.frames_between(0, frames), first.index_between(0, rows))
    resumed.continue_episode(first.episode_start)
    assert resumed.counts == first.counts and resumed.episode_start == first.episode_start
    for t, stack in enumerate(stacks[25:], start=25):
        resumed.add(stack)
        if t == 30:
            resumed.new_episode()
    a, b = whole.build(), resumed.build()
    np.testing.assert_array_equal(np.asarray(b), stacks)
    np.testing.assert_array_equal(b.frames, a.frames)    # the same frames, none stored twice
    np.testing.assert_array_equal(b.index, a.index)


def test_frames_between_gives_the_stored_frames_across_blocks():
    rng = np.random.default_rng(1)
    frames = rng.integers(0, 255, size=(40, 8, 8), dtype=np.uint8)
    builder = FrameStacksBuilder(block=7)
    for k in range(0, 40, 4):
        builder.add(frames[k:k + 4])      # distinct frames: each stored once, in order
    assert builder.counts == (40, 10)
    for start, stop in [(0, 40), (3, 20), (6, 8), (13, 14), (9, 9), (30, 40)]:
        np.testing.assert_array_equal(builder.frames_between(start, stop), frames[start:stop])
    np.testing.assert_array_equal(builder.index_between(2, 5),
                                  np.arange(8, 20).reshape(3, 4))


def test_save_interval():
    assert save_interval(1_000_000) == 50_000
    assert save_interval(200_000) == 25_000
    assert save_interval(1500) == 256


def _policy(kind, seed=3):
    if kind is None:
        return None
    low, high = np.array([-3.0], np.float32), np.array([3.0], np.float32)
    return exploration_policy(BCOOptions(exploration=kind), low, high, seed)


def _progress(folder, every=256, steps=1200, seed=3):
    return CollectProgress(folder, "exploration_0", {"round": 0, "steps": steps,
                                                     "seed": seed}, every)


@pytest.mark.parametrize("kind", ["multiscale", "uniform", None])
def test_a_stopped_collect_resumed_is_the_uninterrupted_collect(kind, tmp_path, monkeypatch,
                                                                capsys):
    """Stopped after its second save (in mid-episode: InvertedPendulum's episodes under
    exploration are short, so the stop falls after several resets), then resumed."""
    whole_stacks, whole_actions = collect(ENV, _policy(kind), 1200, 3)
    save = CollectProgress.save

    def save_then_stop(self, steps_done, *args):
        save(self, steps_done, *args)
        if steps_done == 512:
            raise Stopped
    monkeypatch.setattr(CollectProgress, "save", save_then_stop)
    with pytest.raises(Stopped):
        collect(ENV, _policy(kind), 1200, 3, _progress(tmp_path))
    monkeypatch.setattr(CollectProgress, "save", save)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "exploration_0.part0.npz", "exploration_0.part1.npz", "exploration_0.progress.pt"]
    saved = _progress(tmp_path).load()
    assert saved["steps"] == 512 and saved["episode"] > 0
    # a fresh policy object: its RNG comes from the progress, not from the first process
    progress = _progress(tmp_path)
    stacks, actions = collect(ENV, _policy(kind, seed=99), 1200, 3, progress)
    assert "at step 512 of 1,200" in capsys.readouterr().out
    np.testing.assert_array_equal(actions, whole_actions)
    np.testing.assert_array_equal(stacks.index, whole_stacks.index)
    np.testing.assert_array_equal(stacks.frames, whole_stacks.frames)
    assert progress._parts == 4       # saved again at 768 and 1024, never after the last
    progress.clear()
    assert not list(tmp_path.iterdir())


def test_the_progress_of_another_collect_is_refused(tmp_path, monkeypatch):
    save = CollectProgress.save

    def save_then_stop(self, steps_done, *args):
        save(self, steps_done, *args)
        raise Stopped
    monkeypatch.setattr(CollectProgress, "save", save_then_stop)
    with pytest.raises(Stopped):
        collect(ENV, _policy("uniform"), 1200, 3, _progress(tmp_path))
    monkeypatch.setattr(CollectProgress, "save", save)
    with pytest.raises(ValueError, match="another collect"):
        _progress(tmp_path, seed=4).load()
    identity = {"config.env_id": ENV, "config.seed": 3, "config.steps": 1200}
    with pytest.raises(ValueError, match="belongs to a run"):
        CollectProgress(tmp_path, "exploration_0", {"round": 0, "steps": 1200, "seed": 3},
                        256, identity).load()
    part = tmp_path / "exploration_0.part0.npz"
    with np.load(part) as saved:
        whole = {key: saved[key] for key in ("frames", "index", "actions")}
    np.savez(part, **{**whole, "actions": whole["actions"][:-1]})   # one action short
    with pytest.raises(ValueError, match="255 actions"):
        _progress(tmp_path).load()
    part.unlink()
    with pytest.raises(ValueError, match="part0.npz is missing"):
        _progress(tmp_path).load()
    with pytest.raises(ValueError, match="every must be >= 1"):
        CollectProgress(tmp_path, "x", {}, 0)
