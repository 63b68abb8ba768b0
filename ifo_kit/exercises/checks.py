"""The tests behind each exercise.

Every test runs on inputs of its own (seeded random ones, and a few chosen so that common
slips give a different answer), compares the answer with the kit's own code on them, and
raises :class:`~ifo_kit.exercises.WrongAnswer` saying what is wrong: a shape, a sign, or
an input on which the answer misbehaves, beside the answer's own value. The message never
holds the expected expression or value; the value is kept on the exception (``expected``)
for the kit's tests, which check that it is not shown.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ifo_kit.exercises.core import WrongAnswer, as_numpy, exercise


def _fmt(values, digits: int = 3) -> str:
    """A short printed form of the student's value (or of an input)."""
    array = np.asarray(values, dtype=float)
    if array.ndim == 0:
        return f"{float(array):.{digits}g}"
    shown = [float(f"{v:.{digits}g}") for v in array.ravel()[:6]]
    return str(shown)[:-1] + (", ...]" if array.size > 6 else "]")


def _close(a, b, rtol: float = 1e-4, atol: float = 1e-6) -> bool:
    return bool(np.allclose(a, b, rtol=rtol, atol=atol))


def _call(fn, *args, what: str):
    """``fn(*args)`` with numpy arrays, else with torch tensors (as PPO's and D's code
    pass them), so an answer written for either works; the stub's error goes through."""
    import torch

    errors = []
    for convert in (np.copy, torch.as_tensor):
        try:
            return fn(*[convert(a) if isinstance(a, np.ndarray) else a for a in args])
        except NotImplementedError:
            raise
        except Exception as error:  # noqa: BLE001  reported once both failed
            errors.append(f"{type(error).__name__}: {error}")
    raise WrongAnswer(f"{what}: your function fails on numpy arrays ({errors[0]}) and on "
                      f"torch tensors ({errors[1]})")


def _array(value, what: str, expected, shape=None) -> np.ndarray:
    """The answer as a float array of ``expected``'s shape (or ``shape``), else
    ``WrongAnswer`` naming what it is."""
    want = np.shape(expected) if shape is None else shape
    try:
        array = as_numpy(value)
    except (TypeError, ValueError):
        raise WrongAnswer(f"{what}: your answer {value!r} is not a number or an array of "
                          f"numbers", expected) from None
    if array is None:
        raise WrongAnswer(f"{what}: your function returned None (is a `return` missing?)",
                          expected)
    if array.shape != want and not (want == () and array.size == 1):
        raise WrongAnswer(f"{what}: your answer has shape {array.shape}; the exercise asks "
                          f"for " + ("one number" if want == () else f"shape {want}"), expected)
    return array.reshape(want)


def _scalar(value, what: str, expected=None) -> float:
    return float(_array(value, what, expected, shape=()))


def _answer(fn, kit, *args, case: str):
    """(``fn``'s answer on ``args`` (lists as float arrays) as one number, ``kit(*args)``)."""
    expected = kit(*args)
    args = [np.asarray(a, float) if isinstance(a, (list, np.ndarray)) else a for a in args]
    return _scalar(_call(fn, *args, what=case), case, expected), expected


def _judge(got, expected, what: str, slips=(), otherwise: str = "your answer ({got}) "
           "differs from the kit's", keep=None, **tolerance) -> None:
    """Pass if ``got`` matches ``expected``; else raise ``WrongAnswer`` (keeping ``keep``,
    default ``expected``) with the message of the first slip ``(value or predicate of
    got, message)`` that ``got`` matches, else ``otherwise``; ``{got}`` shows the answer."""
    if _close(got, expected, **tolerance):
        return
    message = next((message for slip, message in slips
                    if (slip(got) if callable(slip) else _close(got, slip, **tolerance))),
                   otherwise)
    raise WrongAnswer(f"{what}: " + message.format(got=_fmt(got)),
                      expected if keep is None else keep)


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
    """The policy loss SB3's ``PPO.train`` logs (``train/policy_gradient_loss``) on samples
    with these probability ratios and advantages (no advantage normalisation): its update
    runs on a buffer whose old log-probabilities make ``pi_new / pi_old`` equal ``ratio``."""
    import torch
    from stable_baselines3.common.buffers import RolloutBuffer

    model = _ppo_probe()
    ratio = np.asarray(ratio, dtype=np.float64).ravel()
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
    buffer.advantages[:] = np.asarray(advantage, dtype=np.float64).reshape(n, 1)
    buffer.full = True
    model.rollout_buffer, model.batch_size, model.n_epochs = buffer, n, 1
    model.clip_range = lambda _progress: clip_eps
    model.train()
    return float(model.logger.name_to_value["train/policy_gradient_loss"])


_INSIDE = "inside the clip range nothing is clipped; look at the sign and the product"
_PAST = ("the ratio moved {} where the advantage favours that move: the clip is there to "
         "stop paying for a move that large")
_AGAINST = ("the ratio moved against the advantage: clipping must never make a bad move look "
            "better than it is (PPO's objective is the pessimistic of its two terms)")
#: one-sample cases that tell the usual slips apart: (ratio, advantage, hint)
_SURROGATE_PROBES = ((1.05, 2.0, _INSIDE), (0.9, -1.5, _INSIDE),
                     (1.5, 1.0, _PAST.format("past 1 + eps")),
                     (0.5, -1.0, _PAST.format("below 1 - eps")),
                     (0.5, 1.0, _AGAINST), (1.5, -1.0, _AGAINST))


@exercise("01.clipped_surrogate", "write PPO's clipped surrogate loss (the number PPO "
          "minimises) from the probability ratios, the advantages and the clip range epsilon.")
def _clipped_surrogate(fn) -> str:
    def loss(*args, case):
        return _answer(fn, ppo_policy_loss, *args, case=case)

    sign = "the sign of your loss is wrong: this is the loss PPO minimises, not the " \
           "objective it maximises"
    for ratio, advantage, hint in _SURROGATE_PROBES:
        case = f"one sample with ratio {ratio}, advantage {advantage:+}, clip_eps 0.2"
        got, expected = loss([ratio], [advantage], 0.2, case=case)
        _judge(got, expected, case, [(-expected, sign)],
               f"your loss is {{got}}, not PPO's. Hint: {hint}.")
    got, expected = loss([1.05, 1.05], [2.0, 2.0], 0.2, case="two copies of one sample")
    _judge(got, expected, "two copies of the sample (ratio 1.05, advantage +2.0)", (),
           "your loss is {got}: a batch of copies must give the loss of one copy (the loss "
           "averages over samples)")
    rng = np.random.default_rng(1)
    for eps, n in ((0.1, 64), (0.2, 257), (0.3, 33)):
        ratio = np.exp(rng.normal(0, 0.4, n))
        ratio = ratio[np.abs(np.abs(ratio - 1) - eps) > 1e-3]   # none exactly at the clip
        case = f"{len(ratio)} random samples with clip_eps {eps}"
        got, expected = loss(ratio, rng.normal(0, 1, len(ratio)), eps, case=case)
        _judge(got, expected, case, (), "your loss is {got}, not the loss SB3's PPO computes "
               "on them (each single-sample case passed: does clip_eps reach your code?)")
    return ("it matches the policy loss SB3's PPO logs (train/policy_gradient_loss) on "
            "random batches and on every clipping case.")


@exercise("01.stderr", "return the standard error of the mean of `returns` (returns from "
          "several episodes).")
def _stderr(fn) -> str:
    from ifo_kit.results.uncertainty import mean_and_stderr

    for returns in (np.array([1.0, 2.0, 3.0, 4.0, 5.0]), np.array([10.0, 30.0]),
                    np.random.default_rng(1).normal(1000, 177, size=20)):
        expected, n = mean_and_stderr(returns)[1], len(returns)
        what = f"returns {_fmt(returns)} (n = {n})"
        _judge(_scalar(fn(returns.copy()), what, expected), expected, what, [
            (expected * math.sqrt((n - 1) / n), "your standard error ({got}) is too small by "
             "sqrt((n-1)/n): which standard deviation estimates the spread of n samples "
             "without bias?"),
            (expected * math.sqrt(n), "your answer ({got}) is the spread of one episode's "
             "return, not of the mean of n of them")], rtol=1e-6, atol=1e-8)
    return "the mean of n episodes varies sqrt(n) times less than one episode does."


@exercise("01.episodes_needed", "return the fewest episodes n whose standard error "
          "sigma / sqrt(n) is at most `target`.")
def _episodes_needed(fn) -> str:
    for sigma, target in [(177.0, 20.0), (1955.0, 100.0), (1.0, 1.0), (30.0, 1.0), (0.5, 2.0)]:
        n = fn(sigma, target)
        case = f"sigma={sigma}, target={target}"
        if not isinstance(n, (int, np.integer, float)) or int(n) != n or n < 1:
            raise WrongAnswer(f"{case}: your answer {n!r} is not a whole number >= 1")
        if sigma / np.sqrt(n) > target:
            raise WrongAnswer(f"{case}: with your {int(n)} episodes the standard error is "
                              f"{sigma / np.sqrt(n):.4g}, above the target")
        if n > 1 and sigma / np.sqrt(n - 1) <= target:
            raise WrongAnswer(f"{case}: {int(n)} episodes reach the target, but so do fewer")
    return "halving the error bar costs four times the episodes."


# ============================================================================ notebook 02

def kit_stream_stacks(frames: np.ndarray, episode_starts: np.ndarray, k: int = 4) -> np.ndarray:
    """The stacks (N, k, H, W) of a stream of frames from the kit's ``envs.frame_stacks``:
    row i's newest frame is ``frames[i]``; an episode's first frame o_0 gets o_0 ``k``
    times, its later frames ``frame_stacks`` of the episode cut to the newest ``k``."""
    from ifo_kit.envs import frame_stacks

    starts = np.flatnonzero(episode_starts)
    rows = []
    for start, end in zip(starts, [*starts[1:], len(frames)]):
        rows.append(np.repeat(frames[start][None, None], k, axis=1))
        if end - start > 1:
            rows.append(frame_stacks(frames[start:end])[:, 4 - k:])
    return np.concatenate(rows)


def _stream(rng, lengths):
    """Frames of episodes of these lengths, one after the other; every frame distinct."""
    n = sum(lengths)
    frames = rng.integers(0, 256, (n, 64, 64), dtype=np.uint8)
    frames[:, 0, 0], frames[:, 0, 1] = np.arange(n) % 256, np.arange(n) // 256
    starts = np.zeros(n, bool)
    starts[np.cumsum([0, *lengths[:-1]])] = True
    return frames, starts


@exercise("02.frame_stacks", "build every frame's stack of k frames (oldest first, newest = "
          "that frame) from a stream of several episodes, never crossing an episode start.")
def _frame_stacks(fn) -> str:
    rng = np.random.default_rng(2)
    for lengths, k in [((5, 3, 7), 4), ((2, 9, 1, 4), 4), ((6, 6), 2), ((4, 2, 5), 3), ((8,), 4)]:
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
        if not np.array_equal(got, expected):
            raise WrongAnswer(_explain_stack(got, expected, frames, starts, what), expected)
    return ("one stack per frame; an episode's first frames repeat its own first frame, "
            "whatever came before it in the stream.")


def _explain_stack(got, expected, frames, starts, what) -> str:
    """What is wrong in the first wrong row of ``got``."""
    episode = np.cumsum(starts) - 1
    first_of = np.flatnonzero(starts)[episode]
    lookup = {frame.tobytes(): i for i, frame in enumerate(frames)}
    row = next(r for r in range(len(got)) if not np.array_equal(got[r], expected[r]))
    source = [lookup.get(slot.tobytes()) for slot in got[row]]
    where = (f"{what}: row {row} (frame {row - first_of[row]} of episode {episode[row]}) "
             f"holds stream frames {source}")
    if None in source:
        return f"{where}: None is a slot that holds no frame of the input; copy whole " \
               "frames, do not compute new ones"
    for wrong, message in (
            (any(s > row for s in source), "a stack must not hold frames that come after "
             "its own newest frame"),
            (any(episode[s] != episode[row] for s in source), "some of them belong to "
             "another episode; a stack never crosses an episode start"),
            (source != sorted(source), "not in time order (oldest first, newest last)"),
            (source[-1] != row, "the newest frame of row i's stack is frame i itself")):
        if wrong:
            return f"{where}: {message}"
    return f"{where}: look at how the slots before the episode's first frame are filled, " \
           "and at the spacing of the frames"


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
        return _answer(fn, kit_disc_loss, imitator, expert, case=case)

    right = [6.0, 5.0, 7.0], [-6.0, -5.0, -7.0]       # D right on every stack
    got_right, expected = loss(*right, "D right on every stack")
    got_wrong, _ = loss(right[1], right[0], "D wrong on every stack")
    shown = f"imitator logits {right[0]}, expert logits {right[1]}"
    finite = np.isfinite([got_right, got_wrong])
    for wrong, message in (
            (finite[0] and got_right < 0, f"{shown} (D right on every stack): your loss is "
             "below 0; a cross-entropy never is: check the sign"),
            (finite.all() and got_right > got_wrong, f"your loss is larger with D right on "
             f"every stack ({shown}) than with D wrong on every one (the same logits the "
             "other way round): the classes are swapped (which class does D call 1? which "
             "argument comes first?)")):
        if wrong:
            raise WrongAnswer(message, expected)
    got_once, expected = loss([0.5], [2.0] * 9, "one imitator stack, nine expert stacks")
    got_thrice, _ = loss([0.5] * 3, [2.0] * 9, "the imitator stack three times")
    case = "one imitator stack (logit 0.5) against nine expert stacks (logit 2.0)"
    _judge(got_once, got_thrice, case, (), f"your loss is {{got}}; the same imitator stack "
           f"three times gives {_fmt(got_thrice)}: each expectation is over its own class, "
           f"so repeating a class's stacks must not change the loss", keep=expected)
    _judge(got_once, expected, case, (), "your loss is {got}, not D's loss")
    for imitator, expert in (([0.3], [100.0]), ([-100.0], [-2.0]), ([-1000.0], [1000.0])):
        case = f"imitator logits {imitator}, expert logits {expert}"
        got, expected = loss(imitator, expert, case)
        _judge(got, expected, case, [(lambda g: not np.isfinite(g), f"your loss is {got}: a "
               "sigmoid that rounds to 0 or 1 makes a log infinite; compute the loss from the "
               "logits without forming D")], "your loss is {got}, not D's loss (finite, but "
               "not the right number: where does a large logit lose precision?)")
    rng = np.random.default_rng(3)
    for n_i, n_e in ((37, 53), (128, 128), (5, 200)):
        case = f"{n_i} random imitator logits and {n_e} random expert logits"
        got, expected = loss(rng.normal(1, 3, n_i), rng.normal(-1, 3, n_e), case)
        _judge(got, expected, case, (), "your loss is {got}, not D's loss", rtol=1e-5)
    return "it matches the kit's discriminator_loss, finite for logits of +-1000."


def _rewards(fn, logits, what, expected, slips):
    """Check a reward per logit against ``expected``, after the shared checks (shape,
    finite, not negative) and the exercise's ``slips``."""
    got = _array(_call(fn, logits.astype(np.float32), what=what), what, expected)
    bad = np.flatnonzero(~np.isfinite(got))
    if len(bad):
        raise WrongAnswer(f"your rewards are not finite for the logits "
                          f"{logits[bad[:4]].tolist()} (you return {got[bad[:4]].tolist()}): "
                          f"a sigmoid that rounds to 0 or 1 makes a log infinite; compute the "
                          f"reward from the logit without forming D", expected)
    if (got < 0).any():
        raise WrongAnswer(f"{what}: some of your rewards are negative (e.g. "
                          f"{_fmt(got[got < 0][:3])}); -log of a probability never is: "
                          f"check the sign", expected)
    for wrong, message in slips:
        if wrong(got):
            raise WrongAnswer(message, expected)
    i = int(np.argmax(~np.isclose(got, expected, rtol=1e-5, atol=1e-5)))
    _judge(got[i], expected[i], f"for the logit {logits[i]:g}", (),
           "your reward is {got}, not -log D", rtol=1e-5, atol=1e-5)


@exercise("03.reward_from_logits", "return the imitator's reward r = -log D for every logit, "
          "without forming D, finite for any logit.")
def _reward_from_logits(fn) -> str:
    from ifo_kit.discriminator import reward_from_logits

    logits = np.concatenate([np.linspace(-30.0, 30.0, 61), [-100.0, 100.0, -1000.0, 1000.0]])
    _rewards(fn, logits, "logits from -30 to 30, then -100, 100, -1000, 1000",
             reward_from_logits(_tensor(logits)).numpy(),
             [(lambda got: got[-1] > got[-2] or got[62] > got[61], "your reward is higher for "
               "a logit of +100 than of -100: a high logit means D calls the stack the "
               "imitator's, which must pay less")])
    return "finite for every logit: D itself is never formed."


@exercise("03.reward_if_expert_is_one", "return the imitator's reward from a D trained with "
          "expert = 1 labels.")
def _reward_if_expert_is_one(fn) -> str:
    from ifo_kit.discriminator import reward_from_logits

    logits = np.linspace(-8.0, 8.0, 33)         # the swapped-label network learns -logit
    _rewards(fn, -logits, "the reward from the flipped logits -8..8",
             reward_from_logits(_tensor(logits)).numpy(),
             [(lambda got: got[0] < got[-1], "your reward falls as the flipped logit rises; "
               "with the expert labelled 1, a high flipped logit means 'expert', which must "
               "pay more")])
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
    """The rollout buffer's rewards (T, n_envs) after the kit's ``RewardRelabelCallback``
    (reward scaling off) relabelled one rollout of ``stacks`` (T, n_envs, 4, 64, 64)."""
    from types import SimpleNamespace

    import gymnasium as gym
    import torch
    from stable_baselines3.common.buffers import RolloutBuffer
    from stable_baselines3.common.logger import Logger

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
        got = _array(fn(stacks.copy(), model.logits, bootstrap.copy()), what, expected)
        if _close(got, expected, rtol=1e-5, atol=1e-5):
            continue
        t, e = np.argwhere(bootstrap != 0)[0]
        learned = got - bootstrap
        bad = tuple(np.argwhere(~np.isclose(got, expected, rtol=1e-5, atol=1e-5))[0])
        _judge(got, expected, what, [
            (expected - bootstrap, f"at step t={t}, env {e} the buffer held a time-limit "
             f"bootstrap ({bootstrap[t, e]:.3f}) before the relabel step, and your rewards "
             f"lose it"),
            (lambda _: (learned < -1e-6).any(), "your learned rewards (what you put beyond "
             "the buffer's own) are negative in places; r = -log D is positive"),
            (lambda _: (learned <= 1 + 1e-6).all(), "your learned rewards all lie between 0 "
             "and 1: a probability, not a reward in nats"),
            (lambda g: n_envs > 1 and _close(np.sort(g.ravel()), np.sort(expected.ravel()),
                                             1e-5, 1e-5),
             "your rewards are the right numbers in the wrong places: entry [t, e] must be "
             "the reward of frame_stacks[t, e] (check how you flatten the stacks and reshape "
             "the rewards)")],
               f"your reward at step t={bad[0]}, env {bad[1]} ({got[bad]:.4g}) is not what "
               f"the kit's relabel step writes", rtol=1e-5, atol=1e-5)
    return ("it writes what the kit's RewardRelabelCallback writes into the buffer "
            "(reward scaling off).")


# ============================================================================ notebook 05

VERDICTS = ("above", "below", "undecided")


def _width_hint(half, method, control, level, se, widest) -> str:
    """Why an interval's half-width ``half`` is not Welch's."""
    from statistics import NormalDist

    from ifo_kit.results.uncertainty import t_quantile

    n_a, n_b = len(method), len(control)
    pooled = ((n_a - 1) * np.var(method, ddof=1) + (n_b - 1) * np.var(control, ddof=1)) \
        / (n_a + n_b - 2)
    if _close(half, t_quantile(level, n_a + n_b - 2) * math.sqrt(pooled * (1 / n_a + 1 / n_b)),
              1e-6):
        return ("it pools the two sides' variances (Student's t); Welch's interval keeps each "
                "side's own variance and its own count")
    if _close(half / se, NormalDist().inv_cdf((1 + level) / 2), 1e-4):
        return ("it uses a normal quantile; with three seeds a side the t distribution's "
                "tails matter")
    if half > widest * 2:
        return "it is far too wide: standard deviations instead of standard errors?"
    return "check the standard error of each mean and the degrees of freedom"


@exercise("05.survival_margin", "return the Welch confidence interval (low, high) of "
          "mean(method) - mean(control) at the given level, and whether the method is "
          "'above' the control, 'below' it, or 'undecided'.")
def _survival_margin(fn) -> str:
    from ifo_kit.results.uncertainty import compare_means, mean_and_stderr, t_quantile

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
        what = f"method scores {_fmt(method)}, control scores {_fmt(control)}, level {level}"
        (mean_m, se_m, n_m), (mean_c, se_c, n_c) = map(mean_and_stderr, (method, control))
        effect, se = mean_m - mean_c, math.sqrt(se_m ** 2 + se_c ** 2)
        df = se ** 4 / (se_m ** 4 / (n_m - 1) + se_c ** 4 / (n_c - 1))
        # the kit rounds Welch's df down (t_quantile); an exact fractional df is Welch too
        widest, narrowest = t_quantile(level, df) * se, t_quantile(level, int(df) + 1) * se
        expected = (effect - widest, effect + widest)
        result = fn(list(method), list(control), level)
        if not isinstance(result, (tuple, list)) or len(result) != 3:
            raise WrongAnswer(f"{what}: your function returned {result!r}; the exercise asks "
                              f"for (low, high, verdict)")
        try:
            low, high, verdict = float(result[0]), float(result[1]), result[2]
        except (TypeError, ValueError):
            raise WrongAnswer(f"{what}: low and high must be numbers, got {result!r}") from None
        if verdict not in VERDICTS:
            raise WrongAnswer(f"{what}: the verdict must be one of {VERDICTS}, got {verdict!r}")
        interval = f"your interval [{low:.4f}, {high:.4f}]"
        _judge((low + high) / 2, effect, what, [
            (-effect, "your interval is centred on mean(control) - mean(method); the exercise "
             "asks for the method's margin over the control")],
               f"{interval} is not centred on the difference of the two means",
               keep=expected, rtol=1e-6, atol=1e-9)
        half = (high - low) / 2
        if not narrowest * (1 - 1e-6) <= half <= widest * (1 + 1e-6):
            raise WrongAnswer(f"{what}: {interval} has the wrong width: "
                              + _width_hint(half, method, control, level, se, widest), expected)
        decided = "above" if low > 0 else "below" if high < 0 else "undecided"
        if verdict != decided:
            raise WrongAnswer(f"{what}: {interval} and your verdict {verdict!r}: the "
                              f"verdict must follow from the interval (does it hold 0?)", decided)
        kit = {"win": "above", "loss": "below"}.get(compare_means(method, control, "check")
                                                     .outcome, "undecided")
        if level == 0.95 and verdict != kit and (widest - narrowest) < abs(abs(effect) - widest):
            raise WrongAnswer(f"{what}: your verdict {verdict!r} is not the kit's "
                              f"(ifo_kit.results.compare_means)", kit)
    return ("it agrees with the kit's compare_means: an interval per side's own variance, "
            "and a verdict only when the interval leaves 0 out.")


# ============================================================================ notebook 06

def kit_reward_margin(reward_expert, reward_imitator) -> float:
    """The viewpoint lesson's margin (nats per step): the mean reward over every stack of
    the perfect imitator's episodes minus the same over the random policy's."""
    return float(np.concatenate(reward_expert).mean() - np.concatenate(reward_imitator).mean())


@exercise("06.reward_margin", "given the rewards -log D of every stack, episode by episode, "
          "of the perfect imitator and of the random policy, return the reward margin in "
          "nats per step.")
def _reward_margin(fn) -> str:
    from ifo_kit.discriminator import reward_from_logits

    rng = np.random.default_rng(6)
    for expert_lengths, random_lengths, expert_mean, random_mean in (
            ((400, 380), (12, 30, 19, 25, 8), -3.0, 3.0),     # long expert, short random
            ((90,), (90, 90), 1.0, 1.0), ((1000, 20), (5, 60, 7), -1.0, 2.0)):
        sides = [[reward_from_logits(_tensor(rng.normal(mean, 2.0, n))).numpy() for n in lengths]
                 for lengths, mean in ((expert_lengths, expert_mean),
                                       (random_lengths, random_mean))]
        expected = kit_reward_margin(*sides)
        what = (f"perfect-imitator episodes of {list(expert_lengths)} stacks against random "
                f"episodes of {list(random_lengths)} stacks")
        got = _scalar(fn(*[[r.copy() for r in side] for side in sides]), what, expected)

        def margin(per_episode):
            return np.mean([per_episode(r) for r in sides[0]]) - np.mean(
                [per_episode(r) for r in sides[1]])

        _judge(got, expected, what, [
            (-expected, "your margin has the wrong sign: it is what the perfect imitator is "
             "paid beyond the random policy"),
            (margin(np.sum), "your margin ({got}) compares returns per episode; a random "
             "episode is short, so that mostly measures how long the episodes last. The "
             "margin is per step"),
            (margin(np.mean), "your margin ({got}) gives every episode the same weight, so a "
             "stack of a short episode counts more than one of a long episode; the "
             "expectation is over stacks")],
               "your margin is {got}, not the lesson's reward margin", rtol=1e-6, atol=1e-9)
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
    if set(answer) - fields:
        raise WrongAnswer(f"{sorted(set(answer) - fields)} are not CameraSpec fields", expected)
    if set(answer) - expected:
        raise WrongAnswer(f"{sorted(set(answer) - expected)} in your set does not move the "
                          f"camera: it changes what is filmed", expected)
    if expected - set(answer):
        raise WrongAnswer(f"your set misses {len(expected - set(answer))} field(s) that move "
                          f"or aim the camera", expected)
    return "robot_rgb changes what is filmed, the other fields where it is filmed from."
