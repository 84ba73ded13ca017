env: QuadrupedEnv
env_num_agents: 4
env_obs_dim: 36
env_state_dim: 68
env_obs_agent_id_column: 31
learner_agents: 1
actor_input_dim: 68
num_choices: 0
action_dim: 12
appended_agent_id: false
team_reward: true
samples_per_iteration: 196608
resumes:
- iteration: 240
  samples: 47185920
  checkpoint: runs/gpu_session/table1/walk1_ppo_seed1/checkpoints/latest.pt
  worlds: 'reset: no environment state'
  code_revision: f3588261a431
  utc: '2026-12-25T04:11:22+00:00'
world_size: 1
device: cuda:0
code_revision: f3588261a431
torch: 2.11.0+cu130
python: 3.12.3
