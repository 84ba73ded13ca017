env: QuadrupedEnv
env_num_agents: 4
env_obs_dim: 40
env_state_dim: 72
env_obs_agent_id_column: 31
learner_agents: 4
actor_input_dim: 40
num_choices: 2
action_dim: 3
appended_agent_id: false
team_reward: true
samples_per_iteration: 196608
resumes:
- iteration: 240
  samples: 47185920
  checkpoint: runs/gpu_session/failure/fail1-limp_ours_seed0/checkpoints/latest.pt
  worlds: 'reset: no environment state'
  code_revision: 211a460cf0bd
  utc: '2026-12-24T20:12:07+00:00'
world_size: 1
device: cuda:0
code_revision: 211a460cf0bd
torch: 2.11.0+cu130
python: 3.12.3
