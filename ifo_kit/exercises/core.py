"""The exercises' machinery: the registry, :func:`check`, and the helpers the checks
share (``ifo_kit.exercises`` re-exports all of it; the checks themselves are in
:mod:`ifo_kit.exercises.checks`)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

#: Environment variable that makes :func:`check` test the reference solutions.
SOLUTIONS_ENV = "IFO_SOLUTIONS"


class ExerciseNotDone(AssertionError):
    """The answer is still the stub (raised by a test; :func:`check` reports it and goes on)."""


class WrongAnswer(AssertionError):
    """The answer disagrees with the exercise's test.

    ``str(error)`` is the feedback shown to the student. ``expected`` keeps, out of the
    message, what the test compared against, so the kit's tests can make sure the
    feedback never gives it away.
    """

    def __init__(self, message: str, expected: Any = None):
        super().__init__(message)
        self.expected = expected


def solutions_enabled() -> bool:
    """True when ``IFO_SOLUTIONS=1``: checks then test the reference solutions."""
    return os.environ.get(SOLUTIONS_ENV, "") == "1"


@dataclass(frozen=True)
class Exercise:
    """One exercise: ``test(answer, **context)`` raises ``WrongAnswer`` or returns a message.

    ``prompt`` says what to write, in words that do not give the answer away.
    """

    key: str
    prompt: str
    test: Callable[..., str]


EXERCISES: dict[str, Exercise] = {}


def exercise(key: str, prompt: str):
    """Register ``test`` as the check of exercise ``key`` (decorator)."""
    def register(test):
        EXERCISES[key] = Exercise(key, prompt, test)
        return test
    return register


def reference_solution(key: str) -> Any:
    """The reference answer of exercise ``key`` (a function or a value)."""
    from ifo_kit.exercises import solutions

    return solutions.SOLUTIONS[key]


def check(key: str, answer: Any, **context) -> Any:
    """Test ``answer`` to exercise ``key``, print the verdict and return what to use next.

    Use it as ``x = exercises.check(KEY, x)``. ``context`` passes what the test needs
    from the notebook (e.g. a table of the runs).

    Returns:
        ``answer`` when it passes; the reference solution when ``answer`` is still the
        stub (after printing that the exercise is not done yet) or when ``IFO_SOLUTIONS=1``.

    Raises:
        KeyError: ``key`` names no exercise.
        WrongAnswer: ``answer`` fails the test; the message says what is wrong.
    """
    entry = EXERCISES[key]
    if solutions_enabled():
        reference = reference_solution(key)
        message = entry.test(reference, **context)
        print(f"Exercise {key}: correct. {message}".strip()
              + f"  [{SOLUTIONS_ENV}=1: the reference solution was checked and is used below]")
        return reference
    if answer is Ellipsis:
        print(_not_done(entry))
        return reference_solution(key)
    try:
        message = entry.test(answer, **context)
    except (NotImplementedError, ExerciseNotDone):
        print(_not_done(entry))
        return reference_solution(key)
    print(f"Exercise {key}: correct. {message}".strip())
    return answer


def is_done(key: str, answer: Any, **context) -> bool:
    """True when ``answer`` passes exercise ``key``'s test (False for the stub); prints nothing.

    Raises ``WrongAnswer`` like :func:`check` for an answer that is written but wrong.
    """
    if answer is Ellipsis:
        return False
    try:
        EXERCISES[key].test(answer, **context)
    except (NotImplementedError, ExerciseNotDone):
        return False
    return True


def _not_done(entry: Exercise) -> str:
    return (f"Exercise {entry.key} is not done yet: {entry.prompt} Replace the stub "
            f"(`raise NotImplementedError` or `...`) with your code and run the cell again; "
            f"until then the lesson goes on with the kit's reference solution. "
            f"(To run every exercise with the reference solutions, start Jupyter with "
            f"{SOLUTIONS_ENV}=1.)")


def as_numpy(value) -> np.ndarray | None:
    """A torch tensor, array or number as a float64 array (None stays None)."""
    if value is None:
        return None
    if hasattr(value, "detach"):
        value = value.detach().cpu().numpy()
    return np.asarray(value, dtype=float)


def expect_close(got, expected, what: str, rtol: float = 1e-6, atol: float = 1e-8) -> None:
    """Raise ``WrongAnswer`` unless ``got`` matches ``expected`` (numbers or arrays).

    The message names the case (``what``), the shape when it differs and the student's
    value, never ``expected``.
    """
    expected = np.asarray(expected, dtype=float)
    try:
        got_array = as_numpy(got)
    except (TypeError, ValueError):
        raise WrongAnswer(f"{what}: your answer {got!r} is not a number or an array of "
                          f"numbers", expected) from None
    if got_array is None:
        raise WrongAnswer(f"{what}: your function returned None (is a `return` missing?)",
                          expected)
    if got_array.shape != expected.shape:
        raise WrongAnswer(f"{what}: your answer has shape {got_array.shape}; the exercise asks "
                          f"for shape {expected.shape}", expected)
    if not np.isfinite(got_array).all():
        raise WrongAnswer(f"{what}: your answer is not finite (inf or nan) where it should be",
                          expected)
    if not np.allclose(got_array, expected, rtol=rtol, atol=atol):
        shown = np.round(got_array, 6).tolist() if got_array.size <= 8 else "an array"
        raise WrongAnswer(f"{what}: your answer ({shown}) differs from the kit's", expected)


def reveal(guess, measured, what: str, fmt: str = "{:.3f}") -> None:
    """Print a predict-then-run verdict: the student's ``guess`` beside ``measured``."""
    shown = fmt.format(measured) if isinstance(measured, (int, float, np.floating)) else measured
    if guess is None:
        print(f"{what}: measured {shown}. (No guess written: next time, guess first.)")
    else:
        print(f"{what}: you guessed {guess}, measured {shown}.")
