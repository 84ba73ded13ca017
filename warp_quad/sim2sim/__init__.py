"""Sim-to-sim check: the policy in plain MuJoCo (the C engine, on the CPU) on the same MJCF asset.

Our PD law, action layer and task (observations, centre-of-mass target, terminations, Table 1 metrics) are
reimplemented here on the host in numpy; the RMP layer runs through the public `warp_quad.rmp` API on the CPU.
Nothing here uses Newton, so a policy that exploits a quirk of Newton's contact or actuation model shows it as
a gap between the two engines' metrics (docs/PLAY.md lists the differences found).

Layer: above env / rmp / learn (configs, geometry, layouts) and eval (the rollout loop, the record); below playback.
"""
