# Paper run: walk2 x ppo  (Wang, Sagawa, Yoshiyasu 2024, Table 1 / Figure 4)
#   python -m warp_quad.train --config configs/walk2_ppo.yaml            # on a GPU (default device)
#   python -m warp_quad.train --config configs/walk2_ppo.yaml --device cpu --num-envs 128 --max-samples 2e5
# Task: LF and RF penalised: upright on the hind legs; centre-of-mass target 0.75 m, 0.10 m/s (metric values of our asset; the paper's heights have no unit).
# Method: one agent on the 68-dim global state, 12 joint offsets (the paper's PPO baseline).
# Sections env / learner / run as in a run's config.yaml (docs/ARCHITECTURE.md, "Configs"); flags and key=value overrides
# on the command line win over them.
env:
  task:
    name: walk2
  num_envs: 4096        # worlds; the paper does not state its count, 4096 is legged_gym's ANYmal C setting
  seed: 0
  sim:
    stiffness: 85.0               # paper: PD stiffness 85 Nm/rad
    damping: 2.0                  # paper: damping 2 Nm s/rad
    action_scale: 0.5             # paper: action scale 0.5
    dt: 0.005
    decimation: 4                 # ours: 50 Hz control (legged_gym); the paper's 18 Hz is decimation 11
  randomization:
    enabled: true                 # the paper's ranges (docs/ENVIRONMENT.md): pose, yaw, gains, joint errors,
                                  # friction, trunk mass and centre-of-mass height
run:
  method: ppo
  max_samples: 294912000  # environment samples (Figure 4's x-axis): 3000 iterations of 24 steps x 4096 worlds; the paper's walk2 curve takes off after about 70 M
learner:
  # rsl_rl / legged_gym ANYmal C PPO settings; the paper names MAPPO / PPO but not their hyper-parameters
  num_steps_per_env: 24
  num_learning_epochs: 5
  num_mini_batches: 4
  learning_rate: 1.0e-3
  schedule: adaptive
  desired_kl: 0.01
  gamma: 0.99
  lam: 0.95
  clip_param: 0.2
  entropy_coef_continuous: 0.01    # walk2 keeps legged_gym's bonus: 97 % tracking at 100M samples, 46 % without (docs/LEARNER.md)
  entropy_coef_discrete: 0.01     # used by ours only (the RMP-choice head)
  actor_hidden_dims: [512, 256, 128]
  critic_hidden_dims: [512, 256, 128]
  activation: elu
  reward_mode: team               # every agent learns from the paper's team reward R
