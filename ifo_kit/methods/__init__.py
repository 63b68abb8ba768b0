"""Imitation methods. Each module is one method; ``ifo_kit.imitation.train_imitator``
dispatches on the method's name."""

METHODS = ("proprio", "gaifo", "bco", "tcn")
