"""Evaluation: the one rollout loop and evaluate (engine.py), episode metrics (Table 1), the evaluation record (JSON
schema), policy loading, and the report's tables and figures.

Layer: above learn, export and mpc; below sim2sim, usd, playback and the commands.
"""
