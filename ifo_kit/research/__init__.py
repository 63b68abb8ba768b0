"""The research wing: studies that read the kit's shipped tables.

The modules here investigate the method rather than implement it: the discriminator study
(``study``), what D pays on chosen films (``reward_probe``), the kept policies of a learning
curve evaluated again (``curve_policies``), the inverse-model bound of BCO (``inverse_bound``),
how visible an action is in the frames (``visibility``), the viewpoint study (``viewpoint``,
run as ``python -m ifo_kit.research.viewpoint``) and their figures (``plots``). They read the
tables shipped under ``ifo_kit/results/`` and the run folders the core writes.

The layering is one way: the wing imports the core, the core (everything outside this
package, except the command line in ``ifo_kit/cli/``) never imports the wing, not even
inside a function; ``tests/test_layering.py`` checks it.
"""
