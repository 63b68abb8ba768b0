"""GAIfO, the visual baseline (Torabi, Warnell, Stone 2018): the paper's D, loss and
reward, but a CNN policy over the frame stack (no proprioception anywhere)."""

from __future__ import annotations

from functools import partial

from ifo_kit.methods.proprio import run_adversarial

#: CNN policy over the (4, 64, 64) frame stack; no state anywhere.
run = partial(run_adversarial, observation="pixels")
