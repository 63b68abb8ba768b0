"""The paper's method: PPO on an MLP over proprioception, rewarded by a video CNN.

Torabi, Warnell, Stone (IJCAI 2019), Algorithm 1::

    for i in 0..N:
        run pi_theta(a | s) on the proprioceptive state s, record video tau_i
        update D_phi:  min_phi  -( E_tau_i[log D(x)] + E_tau_e[log(1 - D(x))] )
        PPO update of pi_theta with reward r_t = -log D(x_t), entropy bonus

where x_t = (o_{t-2}, o_{t-1}, o_t, o_{t+1}) is transition t's stack of 64x64 frames.
The policy never sees a pixel; D never sees a state.

Pitfall, survival bias: r_t = -log D > 0 for every transition, so in an env that ends
early (InvertedPendulum, Hopper, Walker2d) a longer episode earns more reward whatever
the behaviour. ``control="random-video"`` / ``"constant-reward"`` measure how much of a
result that explains; ``fixed_horizon=True`` removes early termination where possible.
"""

from __future__ import annotations

from functools import partial

from ifo_kit.methods.runner import run_adversarial

#: MLP policy over the proprioceptive state; the discriminator alone sees video.
run = partial(run_adversarial, observation="state")
