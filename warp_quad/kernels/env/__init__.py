"""Kernels of the environment's control step: actuation (joint targets, PD), measurements, rewards and
terminations, observations, masked resets."""
