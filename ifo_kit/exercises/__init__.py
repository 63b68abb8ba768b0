"""Exercises for the lesson notebooks: stubs the student writes, checks, hidden solutions.

A notebook cell holds the student's stub and one call to :func:`check`, whose result is
the answer the rest of the lesson uses::

    def clipped_surrogate(ratio, advantage, clip_eps):
        raise NotImplementedError("your code here")

    clipped_surrogate = exercises.check("01.clipped_surrogate", clipped_surrogate)

``x = exercises.check(KEY, x)`` is the one form: ``check`` returns what to use from then on.

* A stub (``raise NotImplementedError`` in the function, or a value answer left as ``...``)
  is not an error: ``check`` prints that the exercise is not done yet and how to do it, and
  returns the reference solution, so Run All on a fresh kernel reaches the end of the lesson.
* A correct answer prints ``correct`` and is returned as it is.
* A wrong answer raises :class:`WrongAnswer`. Its message says what is wrong (a shape, a
  sign, an input on which the answer misbehaves), never the expected expression or value.
* With ``IFO_SOLUTIONS=1`` every check tests the reference solution instead of the cell's
  answer, says so, and returns it (the pipeline sets it when it executes the lessons).

Every check tests the answer against the kit's own code on inputs of its own (random,
seeded, and a few chosen to tell common slips apart), so a check runs without a notebook.
The reference solutions live in :mod:`ifo_kit.exercises.solutions`, out of the student's
sight.

Predict-then-run experiments use :func:`reveal`: the student writes a guess into a cell
before running the experiment, and ``reveal`` prints the guess beside the measurement.
"""

from ifo_kit.exercises.core import (  # noqa: F401  the package's API
    EXERCISES, Exercise, ExerciseNotDone, SOLUTIONS_ENV, WrongAnswer, as_numpy, check,
    exercise, reference_solution, reveal, solutions_enabled)
from ifo_kit.exercises import checks as _checks  # noqa: E402,F401  registers the exercises
