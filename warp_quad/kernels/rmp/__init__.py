"""Kernels and funcs of the leg RMPs: segment geometry, leg kinematics, the target and collision leaves, the
RMPflow pullback/resolve algebra, the composite per-leg RMP and batched single-leaf kernels (for benchmarks)."""
