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
- iteration: 45
  samples: 8847360
  checkpoint: runs/gpu_session/table1/walk3_ours_seed0/checkpoints/latest.pt
  worlds: 'reset: no environment state'
  code_revision: 3b1a9dc2d8de
  utc: '2026-12-21T22:43:26+00:00'
world_size: 1
device: cuda:0
code_revision: 3b1a9dc2d8de
torch: 2.11.0+cu130
python: 3.12.3
