"""The exercises' machinery: the registry, :func:`check`, :func:`reveal` and the
helpers the checks share (re-exported by :mod:`ifo_kit.exercises`)."""

from __future__ import annotations

import os
from typing import Any, Callable, NamedTuple

import numpy as np

#: Environment variable that makes :func:`check` test the reference solutions.
SOLUTIONS_ENV = "IFO_SOLUTIONS"


class ExerciseNotDone(AssertionError):
    """The answer is still the stub (:func:`check` reports it and goes on)."""


class WrongAnswer(AssertionError):
    """The answer disagrees with the exercise's test. ``str(error)`` is the feedback;
    ``expected`` keeps, out of the message, what the test compared against, so the kit's
    tests can make sure the feedback never gives it away."""

    def __init__(self, message: str, expected: Any = None):
        super().__init__(message)
        self.expected = expected


class Exercise(NamedTuple):
    """``test(answer, **context)`` raises ``WrongAnswer`` or returns a message; ``prompt``
    says what to write without giving the answer away."""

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


def solutions_enabled() -> bool:
    """True when ``IFO_SOLUTIONS=1``: checks then test the reference solutions."""
    return os.environ.get(SOLUTIONS_ENV, "") == "1"


def reference_solution(key: str) -> Any:
    """The reference answer of exercise ``key`` (a function or a value)."""
    from ifo_kit.exercises.solutions import SOLUTIONS

    return SOLUTIONS[key]


def check(key: str, answer: Any, **context) -> Any:
    """Test ``answer`` to exercise ``key`` (``context``: what the test needs from the
    notebook), print the verdict and return what to use next: ``answer`` when it passes,
    the reference solution when it is still the stub or ``IFO_SOLUTIONS=1``.

    Raises:
        KeyError: ``key`` names no exercise.
        WrongAnswer: ``answer`` fails the test; the message says what is wrong.
    """
    entry = EXERCISES[key]
    if solutions_enabled():
        reference = reference_solution(key)
        print(f"Exercise {key}: correct. {entry.test(reference, **context)}".strip()
              + f"  [{SOLUTIONS_ENV}=1: the reference solution was checked and is used below]")
        return reference
    try:
        if answer is Ellipsis:
            raise ExerciseNotDone
        message = entry.test(answer, **context)
    except (NotImplementedError, ExerciseNotDone):
        print(f"Exercise {key} is not done yet: {entry.prompt} Replace the stub "
              f"(`raise NotImplementedError` or `...`) with your code and run the cell again; "
              f"until then the lesson goes on with the kit's reference solution. (To run "
              f"every exercise with the reference solutions, start Jupyter with "
              f"{SOLUTIONS_ENV}=1.)")
        return reference_solution(key)
    print(f"Exercise {key}: correct. {message}".strip())
    return answer


def reveal(guess, measured, what: str, fmt: str = "{:.3f}") -> None:
    """Print a predict-then-run verdict: the student's ``guess`` beside ``measured``."""
    shown = fmt.format(measured) if isinstance(measured, (int, float, np.floating)) else measured
    if guess is None:
        print(f"{what}: measured {shown}. (No guess written: next time, guess first.)")
    else:
        print(f"{what}: you guessed {guess}, measured {shown}.")


def as_numpy(value) -> np.ndarray | None:
    """A torch tensor, array or number as a float64 array (None stays None)."""
    if value is None:
        return None
    if hasattr(value, "detach"):
        value = value.detach().cpu().numpy()
    return np.asarray(value, dtype=float)
