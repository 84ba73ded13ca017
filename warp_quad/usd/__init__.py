"""OpenUSD stages of gaits: shapes, time-sampled transforms and contact markers."""
