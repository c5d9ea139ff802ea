"""Learned residual agents (stable-baselines3 + torch) on top of the scripted policy."""
