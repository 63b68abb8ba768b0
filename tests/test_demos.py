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
