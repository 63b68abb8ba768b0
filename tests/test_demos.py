import os
import re
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from ifo_kit.demos import DemoFormatError, DemoSet, PrivilegedData, load_demos, record_demos
from ifo_kit.evaluation import RandomPolicy
from ifo_kit import make_env


@pytest.fixture(scope="module")
def demos():
    env = make_env("InvertedPendulum-v5")
    return record_demos(RandomPolicy(env.action_space, seed=0), "InvertedPendulum-v5",
                        n_episodes=3, seed=5, progress=False)


def test_record_shapes_and_separation(demos):
    assert demos.n_episodes == 3
    for video, states, actions in zip(demos.videos, demos.privileged.states,
                                      demos.privileged.actions):
        assert video.dtype == np.uint8 and video.shape[1:] == (64, 64)
        assert len(video) == len(states) == len(actions) + 1
    video_only = demos.video_only()
    assert not hasattr(video_only, "privileged") and not hasattr(video_only, "returns")
    assert video_only.stacks().shape == (sum(demos.lengths), 4, 64, 64)
    # A random policy topples the pendulum within a few steps. InvertedPendulum-v5 pays
    # 1 per step and 0 on the terminating step, so return == length - 1.
    np.testing.assert_allclose(demos.returns, np.array(demos.lengths) - 1)


def test_recording_is_seeded(demos):
    env = make_env("InvertedPendulum-v5")
    again = record_demos(RandomPolicy(env.action_space, seed=0), "InvertedPendulum-v5",
                         n_episodes=3, seed=5, progress=False)
    for a, b in zip(demos.videos, again.videos):
        np.testing.assert_array_equal(a, b)


def test_round_trip(demos, tmp_path):
    path = demos.save(tmp_path / "ip.npz")
    loaded = load_demos(path, env_id="InvertedPendulum-v5")
    assert loaded.env_id == demos.env_id and loaded.lengths == demos.lengths
    for a, b in zip(demos.videos, loaded.videos):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(loaded.returns, demos.returns)
    for a, b in zip(demos.privileged.actions, loaded.privileged.actions):
        np.testing.assert_array_equal(a, b)
    assert not list(tmp_path.glob(".*tmp")), "no temporary file is left behind"


def test_truncated_file_rejected(demos, tmp_path):
    path = demos.save(tmp_path / "ip.npz")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(DemoFormatError, match="ip.npz.*corrupt or truncated"):
        load_demos(path)


def test_modified_array_rejected_by_checksum(demos, tmp_path):
    path = demos.save(tmp_path / "ip.npz")
    with np.load(path) as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["frames"] = arrays["frames"].copy()
    arrays["frames"][0, 0, 0] ^= 1
    np.savez(path, **arrays)
    with pytest.raises(DemoFormatError, match="checksum mismatch in array 'frames'"):
        load_demos(path)


def test_wrong_domain_and_foreign_file_rejected(demos, tmp_path):
    path = demos.save(tmp_path / "ip.npz")
    with pytest.raises(DemoFormatError, match="Hopper-v5"):
        load_demos(path, env_id="Hopper-v5")
    foreign = tmp_path / "other.npz"
    np.savez(foreign, x=np.zeros(3))
    with pytest.raises(DemoFormatError, match="not an ifo-kit demo file"):
        load_demos(foreign)
    with pytest.raises(FileNotFoundError):
        load_demos(tmp_path / "missing.npz")


def test_other_version_rejected(demos, tmp_path):
    import json

    path = demos.save(tmp_path / "ip.npz")
    with np.load(path) as npz:
        arrays = {k: npz[k] for k in npz.files}
    header = json.loads(arrays["header"].tobytes())
    header["version"] = 99
    arrays["header"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    np.savez(path, **arrays)
    with pytest.raises(DemoFormatError, match="version 99"):
        load_demos(path)


def test_wrong_dtype_rejected(tmp_path):
    video = np.zeros((3, 64, 64), dtype=np.uint8)
    good = DemoSet("X-v0", [video], np.array([1.0]),
                   PrivilegedData([np.zeros((3, 2))], [np.zeros((2, 1), np.float32)]))
    path = good.save(tmp_path / "x.npz")
    with zipfile.ZipFile(path) as z:
        assert "frames.npy" in z.namelist()
    from ifo_kit import demos as demos_module

    with np.load(path) as npz:
        arrays = {k: npz[k] for k in npz.files}
    import json

    header = json.loads(arrays["header"].tobytes())
    arrays["frames"] = arrays["frames"].astype(np.float32)
    header["sha256"]["frames"] = demos_module._digest(arrays["frames"])
    arrays["header"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    np.savez(path, **arrays)
    with pytest.raises(DemoFormatError, match="dtype float32"):
        load_demos(path)


def _arrays_of(path):
    with np.load(path) as npz:
        return {k: npz[k] for k in npz.files}


def _damaged_files(demos, folder):
    """{case: path} of files that are each damaged in one way."""
    import json

    good = demos.save(folder / "good.npz")
    data = good.read_bytes()
    flipped = bytearray(data)
    flipped[28] ^= 1  # one bit of the first zip entry's header
    cases = {"flipped bit at byte 28": bytes(flipped), "empty": b"",
             "truncated": data[: len(data) // 3], "garbage": b"not a demo file at all" * 10}
    paths = {name: folder / f"{i}.npz" for i, name in enumerate(cases)}
    for name, content in cases.items():
        paths[name].write_bytes(content)
    np.save(folder / "plain.npy", np.zeros(3))
    paths["plain .npy"] = folder / "plain.npy"
    arrays = _arrays_of(good)
    header = json.loads(arrays["header"].tobytes())
    del header["sha256"]
    arrays["header"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    np.savez(folder / "no_sha.npz", **arrays)
    paths["hand-made, no sha256"] = folder / "no_sha.npz"
    arrays["header"] = np.frombuffer(b"[1, 2]", dtype=np.uint8)
    np.savez(folder / "list_header.npz", **arrays)
    paths["header not an object"] = folder / "list_header.npz"
    np.savez(folder / "objects.npz", header=np.array([{"a": 1}], dtype=object),
             frames=0, returns=0, states=0, actions=0)
    paths["pickled objects"] = folder / "objects.npz"
    return paths


def test_every_damaged_file_is_a_demo_format_error_naming_path_and_reason(demos, tmp_path):
    reasons = {"flipped bit at byte 28": "corrupt or truncated", "empty": "not a NumPy .npz",
               "truncated": "corrupt or truncated", "garbage": "not a NumPy .npz",
               "plain .npy": "plain .npy array", "hand-made, no sha256": r"lacks .*'sha256'",
               "header not an object": "not an object", "pickled objects": "Python objects"}
    paths = _damaged_files(demos, tmp_path)
    assert set(paths) == set(reasons)
    for case, path in paths.items():
        with pytest.raises(DemoFormatError) as info:
            load_demos(path)
        message = str(info.value)
        assert message.startswith(f"{path}: "), (case, message)
        assert re.search(reasons[case], message), (case, message)
        assert "\n" not in message and "allow_pickle" not in message, (case, message)


def test_a_folder_or_an_unreadable_file_is_reported_as_such(demos, tmp_path):
    with pytest.raises(IsADirectoryError, match="is a directory, not a demo file"):
        load_demos(tmp_path)
    if os.geteuid() == 0:
        pytest.skip("root reads files whatever their permissions")
    path = demos.save(tmp_path / "locked.npz")
    path.chmod(0)
    try:
        with pytest.raises(PermissionError, match="not readable"):
            load_demos(path)
    finally:
        path.chmod(0o644)


def test_save_clears_a_killed_saves_leftovers(demos, tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True).stdout.strip()
    stale = tmp_path / f".ip.npz.{dead}.tmp"
    stale.write_bytes(b"half a file")
    demos.save(tmp_path / "ip.npz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ip.npz"]


def test_demos_from_another_viewpoint(tmp_path):
    from ifo_kit.domains import get_spec

    env_id = "InvertedPendulum-v5"
    env = make_env(env_id)
    common = dict(n_episodes=1, seed=5, progress=False)
    default = record_demos(RandomPolicy(env.action_space, seed=0), env_id, **common)
    side = record_demos(RandomPolicy(env.action_space, seed=0), env_id,
                        camera={"azimuth": 150.0}, **common)
    assert default.lengths == side.lengths  # same episodes ...
    assert np.abs(side.videos[0].astype(int) - default.videos[0]).mean() > 2  # ... other view
    assert "camera" not in default.meta
    assert side.meta["camera"]["azimuth"] == 150.0
    assert side.meta["camera"]["distance"] == get_spec(env_id).camera.distance
    loaded = load_demos(side.save(tmp_path / "side.npz"))
    assert loaded.meta["camera"] == side.meta["camera"]
