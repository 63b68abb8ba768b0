"""State-only GAIfO trained off-policy, an oracle reference (privileged) for ``proprio-sac``.

``proprio-sac`` with one change: D reads the expert's proprioceptive transitions
(s_t, s_{t+1}) instead of its video (``rewards.TransitionReward``, an MLP over
standardised states, as ``gaifo-state`` under PPO). The policy, SAC, D's schedule
(``SACOptions.disc_every``, ``disc_epochs``), the label convention (expert -> 0), the
reward form, the absorbing state and the checkpoints are ``proprio-sac``'s, so the gap
between the two runs of a seed is what learning from 64x64 video costs under SAC, and
what remains below the expert is what adversarial imitation itself costs at that budget.

The env renders nothing and the replay keeps no frames
(:class:`~ifo_kit.methods.frame_replay.StateReplayBuffer`), so a run is much cheaper
than ``proprio-sac``'s. Of D's options the gradient penalty applies (on standardised
states, as DAC's D over states: ``--disc-option gradient_penalty=10``); the video D's
others (random shift, spectral norm, replay) are refused (``TransitionReward``).
``control`` is refused too: the constant-reward control reads nothing of the expert and
is ``proprio-sac``'s.
"""

from __future__ import annotations

from functools import partial

from ifo_kit.methods import proprio_sac

run = partial(proprio_sac.run, oracle="gaifo-state")
