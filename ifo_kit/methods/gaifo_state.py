"""State-only GAIfO, an oracle reference (privileged): D over the expert's
proprioceptive transitions (s_t, s_{t+1}) (Torabi, Warnell, Stone 2018). See
``ifo_kit.methods`` (the oracle references) and ``ifo_kit.rewards.TransitionReward``."""

from __future__ import annotations

from functools import partial

from ifo_kit.methods.proprio import run_adversarial
from ifo_kit.rewards import TransitionReward

#: MLP policy over proprioception; D reads (s_t, s_{t+1}), never a frame.
run = partial(run_adversarial, observation="state",
              reward_model=partial(TransitionReward, kind="gaifo-state"))
