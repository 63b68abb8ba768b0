"""ifo-kit: imitation learning from video, leveraging proprioception.

Torabi, Warnell, Stone, "Imitation Learning from Video by Leveraging Proprioception",
IJCAI 2019. An imitator watches 64x64 grayscale *videos* of an expert and learns a policy
over its own proprioceptive state, rewarded by a CNN discriminator over 4-frame stacks.
"""

from ifo_kit import _gl  # noqa: F401  (must run before mujoco is imported)
from ifo_kit.domains import DOMAINS, PAPER_DOMAINS, get_spec
from ifo_kit.envs import frame_stacks, make_env
from ifo_kit.evaluation import evaluate, normalized_score
from ifo_kit.experts import Expert, load_expert, train_expert

__all__ = ["DOMAINS", "PAPER_DOMAINS", "Expert", "evaluate", "frame_stacks", "get_spec",
           "load_expert", "make_env", "normalized_score", "train_expert"]

__version__ = "0.1.0"
