env: QuadrupedEnv
env_num_agents: 4
env_obs_dim: 36
env_state_dim: 68
env_obs_agent_id_column: 31
learner_agents: 4
actor_input_dim: 36
num_choices: 2
action_dim: 3
appended_agent_id: false
team_reward: true
samples_per_iteration: 196608
resumes:
- iteration: 225
  samples: 44236800
  checkpoint: runs/gpu_session/std/walk3_ours-gaussian_seed0/checkpoints/latest.pt
  worlds: 'reset: no environment state'
  code_revision: bb872910150e
  utc: '2026-12-25T00:07:20+00:00'
world_size: 1
device: cuda:0
code_revision: bb872910150e
torch: 2.11.0+cu130
python: 3.12.3
