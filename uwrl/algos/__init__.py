"""Algorithms (learned and non-learned), each registered under its config file's name."""
from uwrl.algos import actor_critic, arm_planner, baselines, dagger, dqn, escape_policy, networks, perception, policy_search  # noqa: F401
from uwrl.algos import obstacle_planner  # noqa: F401
from uwrl.algos import depth_planner, quad_expert, wpnet_policy  # noqa: F401
