"""OpenUSD stages of gaits: shapes, time-sampled transforms and contact markers, captured from a policy's rollout.

Layer: above eval (policies and their env); below the export_usd command.
"""
