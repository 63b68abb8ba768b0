"""Oracle references the paper lacks: adversarial imitation from *privileged* expert data.

The paper's learners see only the expert's video. These two read what a video never
gives, so they bound from above what the video-only methods can hope for; the gap
between them and ``proprio`` is what learning from video costs.

* ``gail`` (Ho & Ermon 2016): D over the proprioceptive pair (s_t, a_t), i.e. it uses
  the expert's **states and actions**.
* ``gaifo-state`` (Torabi, Warnell, Stone 2018, state-only GAIfO): D over (s_t, s_{t+1}),
  the expert's **states** but no actions.

Everything else is the paper's loop: the same PPO and MLP policy over proprioception,
the same label convention (expert -> 0, imitator -> 1, ``ifo_kit.discriminator``), the
same loss on logits and the same reward ``r_t = -log D(x_t) = softplus(-logit)``, and the
same schedule (``DiscriminatorConfig``'s learning rate, batch size, epochs per
iteration). Only D's input and network change: an MLP over normalised features instead
of a CNN over frames. The env renders nothing, so these runs are also much cheaper.
"""

from __future__ import annotations

from ifo_kit.rewards import (FEATURES, MIN_STD, FeatureDiscriminator,  # noqa: F401
                             TransitionReward, expert_features, imitator_features)
