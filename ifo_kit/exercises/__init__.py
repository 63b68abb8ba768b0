"""Exercises for the lesson notebooks: stubs the student writes, checks, hidden solutions.

A notebook cell holds the student's stub and one call to :func:`check`::

    def my_normalized_score(R, R_expert, R_random):
        raise NotImplementedError("your code here")

    exercises.check("01.normalized_score", my_normalized_score)

``check`` runs the exercise's test on the answer and raises :class:`ExerciseNotDone` on a
stub (``raise NotImplementedError`` or ``...``) and :class:`WrongAnswer` (with what was
expected) on a wrong answer. The reference solutions live in
:mod:`ifo_kit.exercises.solutions`, out of the student's sight; when ``IFO_SOLUTIONS=1`` (the
pipeline sets it, so CI executes every notebook end to end) ``check`` tests the reference
solution instead of the cell's answer and says so.

Predict-then-run experiments use :func:`reveal`: the student writes a guess into a cell
before running the experiment, and ``reveal`` prints the guess beside the measurement.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

#: Environment variable that makes :func:`check` test the reference solutions.
SOLUTIONS_ENV = "IFO_SOLUTIONS"


class ExerciseNotDone(AssertionError):
    """The answer is still the stub."""


class WrongAnswer(AssertionError):
    """The answer disagrees with the exercise's test."""


def solutions_enabled() -> bool:
    """True when ``IFO_SOLUTIONS=1``: checks then test the reference solutions."""
    return os.environ.get(SOLUTIONS_ENV, "") == "1"


@dataclass(frozen=True)
class Exercise:
    """One exercise: ``test(answer, **context)`` raises ``WrongAnswer`` or returns a message."""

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


def check(key: str, answer: Any, **context) -> None:
    """Test ``answer`` to exercise ``key`` and print the verdict.

    With ``IFO_SOLUTIONS=1`` the reference solution is tested instead of ``answer``.
    ``context`` passes what the test needs from the notebook (e.g. trained runs).

    Raises:
        KeyError: ``key`` names no exercise.
        ExerciseNotDone: ``answer`` is the stub.
        WrongAnswer: ``answer`` fails the test; the message says what was expected.
    """
    entry = EXERCISES[key]
    using_solution = solutions_enabled()
    if using_solution:
        answer = reference_solution(key)
    if answer is Ellipsis:
        raise ExerciseNotDone(_not_done(entry))
    try:
        message = entry.test(answer, **context)
    except NotImplementedError:
        raise ExerciseNotDone(_not_done(entry)) from None
    verdict = f"Exercise {key}: correct. {message}".strip()
    if using_solution:
        verdict += f"  [{SOLUTIONS_ENV}=1: the reference solution was checked]"
    print(verdict)


def _not_done(entry: Exercise) -> str:
    return (f"Exercise {entry.key} is yours to write: {entry.prompt} Replace the stub "
            f"(`raise NotImplementedError` or `...`) and run the cell again. "
            f"(To run the notebook with the reference solutions, start Jupyter with "
            f"{SOLUTIONS_ENV}=1.)")


def expect_close(got, expected, what: str, rtol: float = 1e-6, atol: float = 1e-8) -> None:
    """Raise ``WrongAnswer`` unless ``got`` matches ``expected`` (numbers or arrays)."""
    got_array = np.asarray(got, dtype=float) if got is not None else None
    expected = np.asarray(expected, dtype=float)
    if got_array is None or got_array.shape != expected.shape or not np.allclose(
            got_array, expected, rtol=rtol, atol=atol):
        raise WrongAnswer(f"{what}: expected {np.round(expected, 6).tolist()}, got "
                          f"{None if got_array is None else np.round(got_array, 6).tolist()}")


def reveal(guess, measured, what: str, fmt: str = "{:.3f}") -> None:
    """Print a predict-then-run verdict: the student's ``guess`` beside ``measured``."""
    shown = fmt.format(measured) if isinstance(measured, (int, float, np.floating)) else measured
    if guess is None:
        print(f"{what}: measured {shown}. (No guess written: next time, guess first.)")
    else:
        print(f"{what}: you guessed {guess}, measured {shown}.")


from ifo_kit.exercises import checks as _checks  # noqa: E402,F401  registers the exercises
