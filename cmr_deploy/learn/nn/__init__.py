"""Torch-only: the CMR actor-critic, its baselines (HIM, LCP, naive PPO) and their losses.

Nothing in the runtime path imports this package.
"""
