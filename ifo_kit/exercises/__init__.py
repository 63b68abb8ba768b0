"""Exercises for the lesson notebooks: stubs the student writes, checks, hidden solutions.

A notebook cell holds the student's stub and one call to :func:`check`, whose result the
rest of the lesson uses: ``clipped_surrogate = exercises.check("01.clipped_surrogate",
clipped_surrogate)``.

* A stub (``raise NotImplementedError``, or a value left as ``...``) prints that the
  exercise is not done yet and how to do it, and returns the reference solution, so Run
  All on a fresh kernel reaches the end of the lesson.
* A correct answer prints ``correct`` and is returned as it is.
* A wrong answer raises :class:`WrongAnswer`, saying what is wrong (a shape, a sign, an
  input on which it misbehaves), never the expected expression or value.
* With ``IFO_SOLUTIONS=1`` every check tests and returns the reference solution.

Each check tests the answer against the kit's own code on inputs of its own; the
reference solutions live in :mod:`ifo_kit.exercises.solutions`. Predict-then-run
experiments use :func:`reveal`: the student's guess beside the measurement.
"""

from ifo_kit.exercises.core import (  # noqa: F401  the package's API
    EXERCISES, Exercise, ExerciseNotDone, SOLUTIONS_ENV, WrongAnswer, as_numpy, check,
    exercise, reference_solution, reveal, solutions_enabled)
from ifo_kit.exercises import checks as _checks  # noqa: E402,F401  registers the exercises
