"""The learner: multi-head actors, MAPPO with a centralised critic, and the ppo / mappo baselines.

Modules (docs/LEARNER.md has the environment protocol and the design choices):
config (TrainConfig: env / learner / run sections, LearnerConfig, RunConfig), distributions (HybridDistribution),
networks (MultiHeadActor, CentralisedCritic, ActorCritic), normalization, storage (RolloutStorage, GAE), mappo (MAPPO),
methods (ours / mappo / ppo views of an env), episodes (device-side episode statistics),
checkpoint (files, policy_from_checkpoint), logger (metrics.csv, TensorBoard, progress bar),
runner (Runner: learn loop, checkpoints, resume), env_factory (make_env: the quadruped env of a TrainConfig),
launch (what train runs), output_paths (what a command may read and write).
"""
