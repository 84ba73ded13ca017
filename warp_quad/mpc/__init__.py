"""Sampling-based model-predictive control on the batched simulator (docs/MPC.md)."""
