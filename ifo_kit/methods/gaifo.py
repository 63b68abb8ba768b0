"""GAIfO, the visual baseline (Torabi, Warnell, Stone 2018/2019).

The same discriminator, loss and reward as the paper's method (``proprio``), but the
policy is a CNN over the imitator's own frame stack (o_{t-2}, o_{t-1}, o_t, o_{t+1}):
no proprioception anywhere. Comparing it with ``proprio`` isolates what the state buys.
"""

from __future__ import annotations

from functools import partial

from ifo_kit.methods.proprio import run_adversarial

#: CNN policy over the (4, 64, 64) frame stack; no state anywhere.
run = partial(run_adversarial, observation="pixels")
