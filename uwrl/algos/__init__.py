"""Algorithms (learned and non-learned), each registered under its config file's name."""
from uwrl.algos import dqn, networks  # noqa: F401
