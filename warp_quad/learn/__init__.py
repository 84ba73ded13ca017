"""The learner: multi-head actors, MAPPO with a centralised critic, and the ppo / mappo baselines.

Modules (docs/LEARNER.md has the environment protocol and the design choices):
config (LearnerConfig, TrainConfig), distributions (HybridDistribution), networks (MultiHeadActor,
CentralisedCritic, ActorCritic), normalization, storage (RolloutStorage, GAE), mappo (MAPPO),
methods (ours / mappo / ppo views of an env), episodes (device-side episode statistics),
checkpoint (files), runner (Runner: learn loop, logging, checkpoints, resume).
"""
