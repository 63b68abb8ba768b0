"""The tests behind each exercise.

Every test runs on inputs of its own (seeded random ones, and a few chosen so that common
slips give a different answer), compares the answer with the kit's own code on them,
and raises :class:`~ifo_kit.exercises.WrongAnswer` with what is wrong: a shape, a sign,
or an input on which the answer misbehaves, shown beside the answer's own value. The
message never holds the expected expression or the expected value; the value is kept
on the exception (``expected``) for the kit's tests, which check that it is not shown.
"""

from __future__ import annotations

import functools

import numpy as np

from ifo_kit.exercises.core import WrongAnswer, as_numpy, exercise, expect_close

# Kept under its old name for code that imported it from here.
_as_numpy = as_numpy


def _fmt(values, digits: int = 3) -> str:
    """A short printed form of the student's value (or of an input)."""
    array = np.asarray(values, dtype=float)
    if array.ndim == 0:
        return f"{float(array):.{digits}g}"
    shown = [float(f"{v:.{digits}g}") for v in array.ravel()[:6]]
    return str(shown)[:-1] + (", ...]" if array.size > 6 else "]")


def _call(fn, *args, what: str):
    """``fn(*args)`` with numpy arrays; if that fails, with torch tensors.

    ``args`` are numpy arrays or plain values; arrays go in as arrays first and as float
    tensors second (what PPO's and D's code pass), so an answer written for either works.
    A ``NotImplementedError`` (the stub) goes through.
    """
    import torch

    try:
        return fn(*[a.copy() if isinstance(a, np.ndarray) else a for a in args])
    except NotImplementedError:
        raise
    except Exception as numpy_error:  # noqa: BLE001  try torch before reporting
        try:
            return fn(*[torch.as_tensor(a) if isinstance(a, np.ndarray) else a for a in args])
        except NotImplementedError:
            raise
        except Exception as torch_error:  # noqa: BLE001
            raise WrongAnswer(f"{what}: your function fails on numpy arrays "
                              f"({type(numpy_error).__name__}: {numpy_error}) and on torch "
                              f"tensors ({type(torch_error).__name__}: {torch_error})") from None


def _scalar(value, what: str, expected=None) -> float:
    """The answer as one float, or ``WrongAnswer`` naming its shape."""
    array = as_numpy(value)
    if array is None:
        raise WrongAnswer(f"{what}: your function returned None (is a `return` missing?)",
                          expected)
    if array.size != 1:
        raise WrongAnswer(f"{what}: your function returned shape {array.shape}; the exercise "
                          f"asks for one number (a loss is averaged over the batch)", expected)
    return float(array.reshape(()))


def _close(a: float, b: float, rtol: float = 1e-4, atol: float = 1e-6) -> bool:
    return bool(np.isclose(a, b, rtol=rtol, atol=atol))


# ============================================================================ notebook 01

@functools.lru_cache(maxsize=1)
def _ppo_probe():
    """A tiny SB3 PPO whose ``train()`` computes the clipped surrogate on our samples."""
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import Logger

    class Box(gym.Env):
        observation_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
        action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

        def reset(self, *, seed=None, options=None):
            return np.zeros(3, np.float32), {}

        def step(self, action):
            return np.zeros(3, np.float32), 0.0, True, False, {}

    model = PPO("MlpPolicy", Box(), n_steps=8, batch_size=8, n_epochs=1,
                normalize_advantage=False, device="cpu", seed=0, learning_rate=0.0)
    model.set_logger(Logger(folder=None, output_formats=[]))
    return model


def ppo_policy_loss(ratio, advantage, clip_eps: float) -> float:
    """The policy loss SB3's ``PPO.train`` computes and logs (``train/policy_gradient_loss``)
    on samples with these probability ratios and advantages (no advantage normalisation).

    The kit's experts and imitators are SB3 PPO; this runs its update on a rollout buffer
    whose old log-probabilities are set so that ``pi_new / pi_old`` equals ``ratio``.
    """
    import torch
    from stable_baselines3.common.buffers import RolloutBuffer

    model = _ppo_probe()
    ratio = np.asarray(ratio, dtype=np.float64).ravel()
    advantage = np.asarray(advantage, dtype=np.float64).ravel()
    n = len(ratio)
    buffer = RolloutBuffer(n, model.observation_space, model.action_space, device="cpu",
                           n_envs=1)
    rng = np.random.default_rng(n)
    obs = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
    actions = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
    with torch.no_grad():
        _, log_prob, _ = model.policy.evaluate_actions(torch.as_tensor(obs),
                                                       torch.as_tensor(actions))
    buffer.observations[:] = obs[:, None]
    buffer.actions[:] = actions[:, None]
    buffer.log_probs[:] = (log_prob.double().numpy() - np.log(ratio))[:, None]
    buffer.advantages[:] = advantage[:, None]
    buffer.full = True
    model.rollout_buffer, model.batch_size, model.n_epochs = buffer, n, 1
    model.clip_range = lambda _progress: clip_eps
    model.train()
    return float(model.logger.name_to_value["train/policy_gradient_loss"])


#: one-sample cases that tell the usual slips apart: (ratio, advantage, why it matters)
_SURROGATE_PROBES = (
    (1.05, 2.0, "inside the clip range nothing is clipped; look at the sign and the product"),
    (0.9, -1.5, "inside the clip range nothing is clipped; look at the sign and the product"),
    (1.5, 1.0, "the ratio moved past 1 + eps in the direction the advantage favours: the clip "
               "is there to stop paying for a move that large"),
    (0.5, -1.0, "the ratio moved below 1 - eps where the advantage is negative, the direction "
                "it favours: the clip is there to stop paying for a move that large"),
    (0.5, 1.0, "the ratio moved against the advantage: clipping must never make a bad move "
               "look better than it is (PPO's objective is the pessimistic of its two terms)"),
    (1.5, -1.0, "the ratio moved against the advantage: clipping must never make a bad move "
                "look better than it is (PPO's objective is the pessimistic of its two terms)"),
)


@exercise("01.clipped_surrogate", "write PPO's clipped surrogate loss (the number PPO "
          "minimises) from the probability ratios, the advantages and the clip range epsilon.")
def _clipped_surrogate(fn) -> str:
    eps = 0.2
    for ratio, advantage, why in _SURROGATE_PROBES:
        case = f"one sample with ratio {ratio}, advantage {advantage:+}, clip_eps {eps}"
        expected = ppo_policy_loss([ratio], [advantage], eps)
        got = _scalar(_call(fn, np.array([ratio]), np.array([advantage]), eps, what=case),
                      case, expected)
        if not _close(got, expected):
            if _close(got, -expected):
                raise WrongAnswer(f"{case}: the sign of your loss is wrong: this is the loss "
                                  f"PPO minimises, not the objective it maximises", expected)
            raise WrongAnswer(f"{case}: your loss is {_fmt(got)}, not PPO's. Hint: {why}.",
                              expected)
    twice = np.array([1.05, 1.05]), np.array([2.0, 2.0])
    expected = ppo_policy_loss(*twice, eps)
    got = _scalar(_call(fn, *twice, eps, what="two copies of one sample"), "two samples", expected)
    if not _close(got, expected):
        raise WrongAnswer(f"two copies of the sample (ratio 1.05, advantage +2.0) give "
                          f"{_fmt(got)}: a batch of copies must give the loss of one copy (the "
                          f"loss averages over samples)", expected)
    rng = np.random.default_rng(1)
    for eps, n in ((0.1, 64), (0.2, 257), (0.3, 33)):
        ratio = np.exp(rng.normal(0, 0.4, n))
        ratio = ratio[np.abs(np.abs(ratio - 1) - eps) > 1e-3]   # none exactly at the clip
        advantage = rng.normal(0, 1, len(ratio))
        expected = ppo_policy_loss(ratio, advantage, eps)
        case = f"{len(ratio)} random samples with clip_eps {eps}"
        got = _scalar(_call(fn, ratio, advantage, eps, what=case), case, expected)
        if not _close(got, expected):
            raise WrongAnswer(f"{case}: your loss is {_fmt(got)}, not the loss SB3's PPO "
                              f"computes on them (each single-sample case passed: does "
                              f"clip_eps reach your code?)", expected)
    return ("it matches the policy loss SB3's PPO logs (train/policy_gradient_loss) on "
            "random batches and on every clipping case.")


@exercise("01.stderr", "return the standard error of the mean of `returns` (returns from "
          "several episodes).")
def _stderr(fn) -> str:
    from ifo_kit.results.uncertainty import mean_and_stderr

    cases = [np.array([1.0, 2.0, 3.0, 4.0, 5.0]), np.array([10.0, 30.0]),
             np.random.default_rng(1).normal(1000, 177, size=20)]
    for returns in cases:
        expected = mean_and_stderr(returns)[1]
        got = as_numpy(fn(returns.copy()))
        what = f"returns {_fmt(returns)} (n = {len(returns)})"
        if got is not None and got.size == 1 and np.isfinite(got).all():
            ratio = float(got.reshape(())) / expected
            if _close(ratio, np.sqrt((len(returns) - 1) / len(returns)), rtol=1e-6):
                raise WrongAnswer(f"{what}: your standard error ({_fmt(got)}) is too small by "
                                  f"sqrt((n-1)/n): which standard deviation estimates the "
                                  f"spread of n samples without bias?", expected)
            if _close(ratio, np.sqrt(len(returns)), rtol=1e-6):
                raise WrongAnswer(f"{what}: your answer ({_fmt(got)}) is the spread of one "
                                  f"episode's return, not of the mean of n of them", expected)
        expect_close(got, expected, what)
    return "the mean of n episodes varies sqrt(n) times less than one episode does."


@exercise("01.episodes_needed", "return the fewest episodes n whose standard error "
          "sigma / sqrt(n) is at most `target`.")
def _episodes_needed(fn) -> str:
    for sigma, target in [(177.0, 20.0), (1955.0, 100.0), (1.0, 1.0), (30.0, 1.0), (0.5, 2.0)]:
        n = fn(sigma, target)
        case = f"sigma={sigma}, target={target}"
        if n is None or not isinstance(n, (int, np.integer, float)) or int(n) != n or n < 1:
            raise WrongAnswer(f"{case}: your answer {n!r} is not a whole number >= 1")
        n = int(n)
        if sigma / np.sqrt(n) > target:
            raise WrongAnswer(f"{case}: with your {n} episodes the standard error is "
                              f"{sigma / np.sqrt(n):.4g}, above the target")
        if n > 1 and sigma / np.sqrt(n - 1) <= target:
            raise WrongAnswer(f"{case}: {n} episodes reach the target, but so do fewer")
    return "halving the error bar costs four times the episodes."


# ============================================================================ notebook 02

def _episode_of(starts: np.ndarray) -> np.ndarray:
    """Episode number of every row of a stream (row 0 always starts one)."""
    return np.cumsum(starts) - 1


def kit_stream_stacks(frames: np.ndarray, episode_starts: np.ndarray, k: int = 4) -> np.ndarray:
    """The stacks of a stream of frames, built from the kit's ``envs.frame_stacks``.

    Row i is the stack whose newest frame is ``frames[i]``; the kit's ``frame_stacks`` of
    an episode's frames o_0..o_T gives the rows of o_1..o_T (one per transition), cut to
    their newest ``k`` frames (``k <= 4``); the row of an episode's first frame o_0 holds
    that frame ``k`` times, the same clamp at o_0.
    """
    from ifo_kit.envs import frame_stacks

    starts = np.flatnonzero(episode_starts)
    ends = np.append(starts[1:], len(frames))
    rows = []
    for start, end in zip(starts, ends):
        rows.append(np.repeat(frames[start][None, None], k, axis=1))
        if end - start > 1:
            rows.append(frame_stacks(frames[start:end])[:, 4 - k:])
    return np.concatenate(rows)


def _stream(rng, lengths):
    """Frames of episodes of these lengths, one after the other; every frame distinct."""
    n = sum(lengths)
    frames = rng.integers(0, 256, (n, 64, 64), dtype=np.uint8)
    frames[:, 0, 0] = np.arange(n) % 256            # distinct even where noise repeats
    frames[:, 0, 1] = np.arange(n) // 256
    starts = np.zeros(n, bool)
    starts[np.cumsum([0, *lengths[:-1]])] = True
    return frames, starts


@exercise("02.frame_stacks", "build every frame's stack of k frames (oldest first, newest = "
          "that frame) from a stream of several episodes, never crossing an episode start.")
def _frame_stacks(fn) -> str:
    rng = np.random.default_rng(2)
    cases = [((5, 3, 7), 4), ((2, 9, 1, 4), 4), ((6, 6), 2), ((4, 2, 5), 3), ((8,), 4)]
    for lengths, k in cases:
        frames, starts = _stream(rng, list(lengths))
        expected = kit_stream_stacks(frames, starts, k)
        what = (f"a stream of {len(frames)} frames whose episodes last {list(lengths)} frames "
                f"(episode_starts at rows {np.flatnonzero(starts).tolist()}), k={k}")
        got = fn(frames.copy(), starts.copy(), k)
        if got is None:
            raise WrongAnswer(f"{what}: your function returned None (is a `return` missing?)",
                              expected)
        got = np.asarray(got.detach().cpu().numpy() if hasattr(got, "detach") else got)
        if got.shape != expected.shape:
            raise WrongAnswer(f"{what}: your stacks have shape {got.shape}; the exercise asks "
                              f"for one stack per frame, (N, k, 64, 64) = "
                              f"{(len(frames), k, 64, 64)}", expected)
        if got.dtype != np.uint8:
            raise WrongAnswer(f"{what}: your stacks are {got.dtype}; keep the frames' uint8 "
                              f"(a stack of four frames is 16 KB as uint8, 128 KB as float64)",
                              expected)
        if np.array_equal(got, expected):
            continue
        _explain_stack(got, expected, frames, starts, what)
    return ("one stack per frame; an episode's first frames repeat its own first frame, "
            "whatever came before it in the stream.")


def _explain_stack(got, expected, frames, starts, what) -> None:
    """Raise ``WrongAnswer`` naming the first wrong slot of ``got`` and what is wrong there."""
    episode = _episode_of(starts)
    first_of = np.flatnonzero(starts)[episode]
    lookup = {frames[i].tobytes(): i for i in range(len(frames))}
    for row in range(len(got)):
        if np.array_equal(got[row], expected[row]):
            continue
        source = [lookup.get(got[row, j].tobytes()) for j in range(got.shape[1])]
        where = (f"{what}: row {row} (frame {row - first_of[row]} of episode "
                 f"{episode[row]}) holds stream frames {source}")
        if None in source:
            raise WrongAnswer(f"{where}: None is a slot that holds no frame of the input; "
                              f"copy whole frames, do not compute new ones", expected)
        if any(s > row for s in source):
            raise WrongAnswer(f"{where}: a stack must not hold frames that come after its "
                              f"own newest frame", expected)
        if any(episode[s] != episode[row] for s in source):
            raise WrongAnswer(f"{where}: some of them belong to another episode; a stack "
                              f"never crosses an episode start", expected)
        if source != sorted(source):
            raise WrongAnswer(f"{where}: not in time order (oldest first, newest last)",
                              expected)
        if source[-1] != row:
            raise WrongAnswer(f"{where}: the newest frame of row i's stack is frame i itself",
                              expected)
        raise WrongAnswer(f"{where}: look at how the slots before the episode's first frame "
                          f"are filled, and at the spacing of the frames", expected)


# ============================================================================ notebook 03

def _tensor(values):
    import torch

    return torch.as_tensor(np.asarray(values, dtype=np.float64))


def kit_disc_loss(logits_imitator, logits_expert) -> float:
    """The kit's ``discriminator_loss`` (which takes the expert's logits first)."""
    from ifo_kit.discriminator import discriminator_loss

    return float(discriminator_loss(_tensor(logits_expert), _tensor(logits_imitator)))


@exercise("03.disc_loss", "write D's loss from its logits (high logit = imitator) on the "
          "imitator's and on the expert's stacks, stable for any logit.")
def _disc_loss(fn) -> str:
    def loss(imitator, expert, case):
        expected = kit_disc_loss(imitator, expert)
        got = _scalar(_call(fn, np.asarray(imitator, float), np.asarray(expert, float),
                            what=case), case, expected)
        return got, expected

    right = [6.0, 5.0, 7.0], [-6.0, -5.0, -7.0]       # D right on every stack
    got_right, expected = loss(*right, "D right on every stack")
    if np.isfinite(got_right) and got_right < 0:
        raise WrongAnswer(f"imitator logits {right[0]}, expert logits {right[1]} (D right on "
                          f"every stack): your loss is below 0; a cross-entropy never is: "
                          f"check the sign", expected)
    got_wrong, _ = loss(right[1], right[0], "D wrong on every stack")
    if np.isfinite(got_right) and np.isfinite(got_wrong) and got_right > got_wrong:
        raise WrongAnswer(f"your loss is larger with D right on every stack (imitator "
                          f"logits {right[0]}, expert logits {right[1]}) than with D wrong on "
                          f"every one (the same logits the other way round): the classes are "
                          f"swapped (which class does D call 1? which argument comes first?)",
                          expected)
    few, many = [0.5], [2.0] * 9
    got_once, expected = loss(few, many, "one imitator stack, nine expert stacks")
    got_thrice, _ = loss(few * 3, many, "the imitator stack three times")
    if not _close(got_once, got_thrice):
        raise WrongAnswer(f"one imitator stack (logit 0.5) against nine expert stacks (logit "
                          f"2.0) gives {_fmt(got_once)}; the same imitator stack three times "
                          f"gives {_fmt(got_thrice)}: each expectation is over its own class, "
                          f"so repeating a class's stacks must not change the loss", expected)
    if not _close(got_once, expected):
        raise WrongAnswer(f"one imitator stack (logit 0.5), nine expert stacks (logit 2.0): "
                          f"your loss is {_fmt(got_once)}, not D's loss", expected)
    for imitator, expert in (([0.3], [100.0]), ([-100.0], [-2.0]), ([-1000.0], [1000.0])):
        case = f"imitator logits {imitator}, expert logits {expert}"
        got, expected = loss(imitator, expert, case)
        if not np.isfinite(got):
            raise WrongAnswer(f"{case}: your loss is {got}: a sigmoid that rounds to 0 or 1 "
                              f"makes a log infinite; compute the loss from the logits without "
                              f"forming D", expected)
        if not _close(got, expected):
            raise WrongAnswer(f"{case}: your loss is {_fmt(got)}, not D's loss (finite, but "
                              f"not the right number: where does a large logit lose "
                              f"precision?)", expected)
    rng = np.random.default_rng(3)
    for n_i, n_e in ((37, 53), (128, 128), (5, 200)):
        imitator, expert = rng.normal(1, 3, n_i), rng.normal(-1, 3, n_e)
        case = f"{n_i} random imitator logits and {n_e} random expert logits"
        got, expected = loss(imitator, expert, case)
        if not _close(got, expected, rtol=1e-5):
            raise WrongAnswer(f"{case}: your loss is {_fmt(got)}, not D's loss", expected)
    return "it matches the kit's discriminator_loss, finite for logits of +-1000."


@exercise("03.reward_from_logits", "return the imitator's reward r = -log D for every logit, "
          "without forming D, finite for any logit.")
def _reward_from_logits(fn) -> str:
    import torch

    from ifo_kit.discriminator import reward_from_logits

    logits = np.concatenate([np.linspace(-30.0, 30.0, 61), [-100.0, 100.0, -1000.0, 1000.0]])
    expected = reward_from_logits(_tensor(logits)).numpy()       # float64
    what = "logits from -30 to 30, then -100, 100, -1000, 1000"
    got = as_numpy(_call(fn, logits.astype(np.float32), what=what))
    if got is None or got.shape != expected.shape:
        raise WrongAnswer(f"{what}: your rewards have shape "
                          f"{None if got is None else got.shape}; the exercise asks for one "
                          f"reward per logit, {expected.shape}", expected)
    bad = ~np.isfinite(got)
    if bad.any():
        shown = {float(logits[i]): float(got[i]) for i in np.flatnonzero(bad)[:4]}
        raise WrongAnswer(f"your rewards are not finite for the logits {list(shown)} (you "
                          f"return {list(shown.values())}): a sigmoid that rounds to 0 or 1 "
                          f"makes a log infinite; compute the reward from the logit without "
                          f"forming D", expected)
    if (got < 0).any():
        raise WrongAnswer(f"{what}: some of your rewards are negative (e.g. "
                          f"{_fmt(got[got < 0][:3])}); -log of a probability never is: "
                          f"check the sign", expected)
    if got[-1] > got[-2] or got[62] > got[61]:
        raise WrongAnswer("your reward is higher for a logit of +100 than of -100: a high "
                          "logit means D calls the stack the imitator's, which must pay less",
                          expected)
    if not np.allclose(got, expected, rtol=1e-5, atol=1e-5):
        i = int(np.argmax(~np.isclose(got, expected, rtol=1e-5, atol=1e-5)))
        raise WrongAnswer(f"for the logit {logits[i]:g} your reward is {got[i]:.6g}, not -log D",
                          expected)
    del torch
    return "finite for every logit: D itself is never formed."


@exercise("03.reward_if_expert_is_one", "return the imitator's reward from a D trained with "
          "expert = 1 labels.")
def _reward_if_expert_is_one(fn) -> str:
    from ifo_kit.discriminator import reward_from_logits

    logits = np.linspace(-8.0, 8.0, 33)
    flipped = -logits                      # the swapped-label network learns -logit
    expected = reward_from_logits(_tensor(logits)).numpy()
    got = as_numpy(_call(fn, flipped.astype(np.float32), what="flipped logits -8..8"))
    if got is not None and got.shape == expected.shape and np.isfinite(got).all() \
            and got[np.argmax(flipped)] < got[np.argmin(flipped)]:
        raise WrongAnswer("your reward falls as the flipped logit rises; with the expert "
                          "labelled 1, a high flipped logit means 'expert', which must pay more",
                          expected)
    expect_close(got, expected, "the reward from the flipped logits -8..8", rtol=1e-5, atol=1e-5)
    return "the reward is the same function of the stack whichever label the expert gets."


# ============================================================================ notebook 04

class _FixedTrainer:
    """A trainer whose D does not change: the relabel step alone, without D's update."""

    def __init__(self, model):
        self.model = model

    def update(self, stacks):
        return {}


def _spread_discriminator(seed: int = 0):
    """A StackDiscriminator whose logits spread over about +-10 on varied stacks."""
    import torch

    from ifo_kit.discriminator import StackDiscriminator

    torch.manual_seed(seed)
    model = StackDiscriminator().eval()
    last = [m for m in model.modules() if isinstance(m, torch.nn.Linear)][-1]
    stacks, _ = _rollout_case(np.random.default_rng(seed), 16, 4)
    logits = model.logits(stacks.reshape(-1, 4, 64, 64))
    scale = 5.0 / float(logits.std())
    with torch.no_grad():                    # logits of about zero mean and std 5
        last.weight.mul_(scale)
        last.bias.mul_(scale).sub_(float(logits.mean()) * scale)
    return model


def kit_relabel(stacks: np.ndarray, model, buffer_rewards: np.ndarray) -> np.ndarray:
    """Run the kit's ``RewardRelabelCallback`` (reward scaling off) on one rollout.

    ``stacks`` (T, n_envs, 4, 64, 64) uint8 go through the callback's own batching and the
    kit's ``DiscriminatorReward``; returns the rollout buffer's rewards (T, n_envs) after
    the callback relabelled them.
    """
    import torch
    from stable_baselines3.common.buffers import RolloutBuffer
    from stable_baselines3.common.logger import Logger
    import gymnasium as gym
    from types import SimpleNamespace

    from ifo_kit.methods.callback import RewardRelabelCallback
    from ifo_kit.rewards import DiscriminatorReward

    T, n_envs = buffer_rewards.shape
    space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    buffer = RolloutBuffer(T, space, space, device="cpu", n_envs=n_envs)
    buffer.rewards[:] = buffer_rewards
    buffer.full = True
    callback = RewardRelabelCallback(DiscriminatorReward(_FixedTrainer(model)),
                                     scale_rewards=False)
    callback.model = SimpleNamespace(rollout_buffer=buffer, gamma=0.99,
                                     logger=Logger(folder=None, output_formats=[]))
    callback.locals = {"values": torch.zeros(n_envs), "dones": np.zeros(n_envs)}
    callback._on_training_start()
    callback._rollout = {"frame_stack": stacks.copy(),
                         "frame_index": np.ones((T, n_envs), np.int64)}
    callback._step = T
    callback._on_rollout_end()
    return buffer.rewards.astype(np.float64).copy()


def _rollout_case(rng, T: int, n_envs: int):
    """Stacks of varied brightness, and buffer rewards holding a few time-limit bootstraps."""
    level = rng.uniform(0, 255, (T, n_envs, 1, 1, 1))
    stacks = np.clip(level + rng.normal(0, 40, (T, n_envs, 4, 64, 64)), 0, 255).astype(np.uint8)
    bootstrap = np.zeros((T, n_envs), np.float32)
    for _ in range(max(1, T * n_envs // 6)):
        bootstrap[rng.integers(T), rng.integers(n_envs)] = rng.uniform(1.0, 5.0)
    return stacks, bootstrap


@exercise("04.relabel", "return the rollout buffer's rewards after the relabel step: the "
          "learned reward r_t = -log D of every stack, put where the buffer keeps it.")
def _relabel(fn) -> str:
    model = _spread_discriminator()
    rng = np.random.default_rng(4)
    for T, n_envs in ((6, 1), (5, 3), (16, 4)):
        stacks, bootstrap = _rollout_case(rng, T, n_envs)
        expected = kit_relabel(stacks, model, bootstrap)
        what = f"a rollout of T={T} steps in {n_envs} env(s)"
        got = fn(stacks.copy(), model.logits, bootstrap.copy())
        got = as_numpy(got)
        if got is None:
            raise WrongAnswer(f"{what}: your function returned None (return the rewards, "
                              f"(T, n_envs))", expected)
        if got.shape != expected.shape:
            raise WrongAnswer(f"{what}: your rewards have shape {got.shape}; the buffer's are "
                              f"(T, n_envs) = {expected.shape}", expected)
        if np.allclose(got, expected, rtol=1e-5, atol=1e-5):
            continue
        learned = got - bootstrap
        nonzero = np.argwhere(bootstrap != 0)[0]
        t, e = int(nonzero[0]), int(nonzero[1])
        if np.allclose(got, expected - bootstrap, rtol=1e-5, atol=1e-5) and \
                not np.allclose(bootstrap, 0):
            raise WrongAnswer(f"{what}: at step t={t}, env {e} the buffer held a time-limit "
                              f"bootstrap ({bootstrap[t, e]:.3f}) before the relabel step, and "
                              f"your rewards lose it", expected)
        if (learned < -1e-6).any():
            raise WrongAnswer(f"{what}: your learned rewards (what you put beyond the buffer's "
                              f"own) are negative in places; r = -log D is positive", expected)
        if (learned <= 1 + 1e-6).all():
            raise WrongAnswer(f"{what}: your learned rewards all lie between 0 and 1: a "
                              f"probability, not a reward in nats", expected)
        if n_envs > 1 and np.allclose(np.sort(got.ravel()), np.sort(expected.ravel()),
                                      rtol=1e-5, atol=1e-5):
            raise WrongAnswer(f"{what}: your rewards are the right numbers in the wrong places: "
                              f"entry [t, e] must be the reward of frame_stacks[t, e] (check "
                              f"how you flatten the stacks and reshape the rewards)", expected)
        bad = np.argwhere(~np.isclose(got, expected, rtol=1e-5, atol=1e-5))[0]
        raise WrongAnswer(f"{what}: your reward at step t={bad[0]}, env {bad[1]} "
                          f"({got[tuple(bad)]:.4g}) is not what the kit's relabel step writes",
                          expected)
    return ("it writes what the kit's RewardRelabelCallback writes into the buffer "
            "(reward scaling off).")


# ============================================================================ notebook 05

VERDICTS = ("above", "below", "undecided")


def _welch_parts(a, b):
    """(difference of means, its standard error, Welch-Satterthwaite df) from the kit's
    ``mean_and_stderr``, the pieces of the kit's ``compare_means``."""
    from ifo_kit.results.uncertainty import mean_and_stderr

    mean_a, se_a, n_a = mean_and_stderr(a)
    mean_b, se_b, n_b = mean_and_stderr(b)
    var_a, var_b = se_a ** 2, se_b ** 2
    df = (var_a + var_b) ** 2 / (var_a ** 2 / (n_a - 1) + var_b ** 2 / (n_b - 1))
    return mean_a - mean_b, float(np.sqrt(var_a + var_b)), df


def _pooled_half_width(a, b, level):
    from ifo_kit.results.uncertainty import t_quantile

    a, b = np.asarray(a, float), np.asarray(b, float)
    n_a, n_b = len(a), len(b)
    pooled = ((n_a - 1) * a.var(ddof=1) + (n_b - 1) * b.var(ddof=1)) / (n_a + n_b - 2)
    return t_quantile(level, n_a + n_b - 2) * np.sqrt(pooled * (1 / n_a + 1 / n_b))


def _unpack_interval(result, what):
    if not isinstance(result, (tuple, list)) or len(result) != 3:
        raise WrongAnswer(f"{what}: your function returned {result!r}; the exercise asks for "
                          f"(low, high, verdict)")
    low, high, verdict = result
    try:
        low, high = float(low), float(high)
    except (TypeError, ValueError):
        raise WrongAnswer(f"{what}: low and high must be numbers, got {result!r}") from None
    if verdict not in VERDICTS:
        raise WrongAnswer(f"{what}: the verdict must be one of {VERDICTS}, got {verdict!r}")
    return low, high, verdict


@exercise("05.survival_margin", "return the Welch confidence interval (low, high) of "
          "mean(method) - mean(control) at the given level, and whether the method is "
          "'above' the control, 'below' it, or 'undecided'.")
def _survival_margin(fn) -> str:
    from ifo_kit.results.uncertainty import compare_means, t_quantile

    rng = np.random.default_rng(5)
    cases = [  # (method, control): unequal spreads and sizes tell Welch from pooled
        (rng.normal(0.45, 0.20, 3), rng.normal(0.29, 0.01, 10), 0.95),
        (rng.normal(0.60, 0.05, 8), rng.normal(0.30, 0.02, 3), 0.95),
        (rng.normal(0.20, 0.02, 5), rng.normal(0.29, 0.01, 4), 0.95),
        (rng.normal(0.33, 0.10, 3), rng.normal(0.29, 0.002, 3), 0.95),
        (rng.normal(0.45, 0.20, 3), rng.normal(0.29, 0.01, 10), 0.80),
        (rng.normal(0.45, 0.20, 6), rng.normal(0.29, 0.05, 4), 0.99),
    ]
    for method, control, level in cases:
        what = (f"method scores {_fmt(method, 3)}, control scores {_fmt(control, 3)}, "
                f"level {level}")
        effect, se, df = _welch_parts(method, control)
        # the kit rounds Welch's df down (t_quantile); an exact fractional df is Welch too
        widest, narrowest = t_quantile(level, df) * se, t_quantile(level, int(df) + 1) * se
        expected = (effect - widest, effect + widest)
        low, high, verdict = _unpack_interval(fn(list(method), list(control), level), what)
        centre, half = (low + high) / 2, (high - low) / 2
        if _close(centre, -effect, 1e-6, 1e-9) and not _close(centre, effect, 1e-6, 1e-9):
            raise WrongAnswer(f"{what}: your interval is centred on mean(control) - "
                              f"mean(method); the exercise asks for the method's margin over "
                              f"the control", expected)
        if not _close(centre, effect, 1e-6, 1e-9):
            raise WrongAnswer(f"{what}: your interval [{low:.4f}, {high:.4f}] is not centred "
                              f"on the difference of the two means", expected)
        if not narrowest * (1 - 1e-6) <= half <= widest * (1 + 1e-6):
            if _close(half, _pooled_half_width(method, control, level), 1e-6):
                hint = ("it pools the two sides' variances (Student's t); Welch's interval "
                        "keeps each side's own variance and its own count")
            elif _close(half / se, _normal_quantile(level), 1e-4):
                hint = ("it uses a normal quantile; with three seeds a side the t "
                        "distribution's tails matter")
            elif half > widest * 2:
                hint = "it is far too wide: standard deviations instead of standard errors?"
            else:
                hint = "check the standard error of each mean and the degrees of freedom"
            raise WrongAnswer(f"{what}: your interval [{low:.4f}, {high:.4f}] has the wrong "
                              f"width: {hint}", expected)
        decided = "above" if low > 0 else "below" if high < 0 else "undecided"
        if verdict != decided:
            raise WrongAnswer(f"{what}: your interval is [{low:.4f}, {high:.4f}] and your "
                              f"verdict {verdict!r}: the verdict must follow from the interval "
                              f"(does it hold 0?)", decided)
        if level == 0.95:
            kit = compare_means(method, control, "check").outcome
            kit_verdict = {"win": "above", "loss": "below"}.get(kit, "undecided")
            if verdict != kit_verdict and (widest - narrowest) < abs(abs(effect) - widest):
                raise WrongAnswer(f"{what}: your verdict {verdict!r} is not the kit's "
                                  f"(ifo_kit.results.compare_means)", kit_verdict)
    return ("it agrees with the kit's compare_means: an interval per side's own variance, "
            "and a verdict only when the interval leaves 0 out.")


def _normal_quantile(level: float) -> float:
    """z with P(|Z| <= z) = level, by bisection on erf (no scipy in the kit)."""
    import math

    lo, hi = 0.0, 10.0
    for _ in range(100):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if math.erf(mid / math.sqrt(2)) < level else (lo, mid)
    return (lo + hi) / 2


# ============================================================================ notebook 06

def _episodes(rng, lengths, logit_mean):
    """Per-episode rewards -log D (the kit's ``reward_from_logits``) of episodes of these
    lengths, from logits around ``logit_mean``."""
    from ifo_kit.discriminator import reward_from_logits

    return [reward_from_logits(_tensor(rng.normal(logit_mean, 2.0, n))).numpy()
            for n in lengths]


def kit_reward_margin(reward_expert, reward_imitator) -> float:
    """The viewpoint lesson's margin: mean reward per stack (nats per step) over every
    stack of the perfect imitator's episodes, minus the same over the random policy's
    (the study's ``model.reward(perfect).mean() - model.reward(random).mean()``, where
    each side's stacks are its episodes' stacks put together)."""
    return float(np.concatenate(reward_expert).mean() - np.concatenate(reward_imitator).mean())


@exercise("06.reward_margin", "given the rewards -log D of every stack, episode by episode, "
          "of the perfect imitator and of the random policy, return the reward margin in "
          "nats per step.")
def _reward_margin(fn) -> str:
    rng = np.random.default_rng(6)
    cases = [((400, 380), (12, 30, 19, 25, 8), -3.0, 3.0),     # long expert, short random
             ((90,), (90, 90), 1.0, 1.0),
             ((1000, 20), (5, 60, 7), -1.0, 2.0)]
    for expert_lengths, random_lengths, expert_mean, random_mean in cases:
        reward_expert = _episodes(rng, expert_lengths, expert_mean)
        reward_imitator = _episodes(rng, random_lengths, random_mean)
        expected = kit_reward_margin(reward_expert, reward_imitator)
        what = (f"perfect-imitator episodes of {list(expert_lengths)} stacks against random "
                f"episodes of {list(random_lengths)} stacks")
        got = _scalar(fn([r.copy() for r in reward_expert], [r.copy() for r in reward_imitator]),
                      what, expected)
        if _close(got, expected, 1e-6, 1e-9):
            continue
        if _close(got, -expected, 1e-6, 1e-9):
            raise WrongAnswer(f"{what}: your margin has the wrong sign: it is what the "
                              f"perfect imitator is paid beyond the random policy", expected)
        sums = (np.mean([r.sum() for r in reward_expert])
                - np.mean([r.sum() for r in reward_imitator]))
        if _close(got, sums, 1e-6):
            raise WrongAnswer(f"{what}: your margin ({_fmt(got)}) compares returns per episode; "
                              f"a random episode is short, so that mostly measures how long "
                              f"the episodes last. The margin is per step", expected)
        per_episode = (np.mean([r.mean() for r in reward_expert])
                       - np.mean([r.mean() for r in reward_imitator]))
        if _close(got, per_episode, 1e-6):
            raise WrongAnswer(f"{what}: your margin ({_fmt(got)}) gives every episode the same "
                              f"weight, so a stack of a short episode counts more than one of "
                              f"a long episode; the expectation is over stacks", expected)
        raise WrongAnswer(f"{what}: your margin is {_fmt(got)}, not the lesson's reward margin",
                          expected)
    return "nats per step, every stack weighing the same, whichever episode it comes from."


@exercise("06.viewpoint_fields", "give the set of CameraSpec fields that move the camera "
          "(not the robot's appearance).")
def _viewpoint_fields(answer) -> str:
    import dataclasses

    from ifo_kit.domains import CameraSpec

    fields = {f.name for f in dataclasses.fields(CameraSpec)}
    expected = fields - {"robot_rgb"}
    if not isinstance(answer, (set, frozenset)):
        raise WrongAnswer(f"your answer {answer!r} is not a set of field names", expected)
    unknown = set(answer) - fields
    if unknown:
        raise WrongAnswer(f"{sorted(unknown)} are not CameraSpec fields", expected)
    if set(answer) - expected:
        raise WrongAnswer(f"{sorted(set(answer) - expected)} in your set does not move the "
                          f"camera: it changes what is filmed", expected)
    if expected - set(answer):
        raise WrongAnswer(f"your set misses {len(expected - set(answer))} field(s) that move "
                          f"or aim the camera", expected)
    return "robot_rgb changes what is filmed, the other fields where it is filmed from."
