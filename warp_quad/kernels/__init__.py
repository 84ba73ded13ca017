"""All device code: `@wp.kernel`s and `@wp.func`s. `env/` steps the batched environment (actuation, measurements,
rewards, observations, resets); `rmp/` evaluates the legs' Riemannian motion policies (kinematics, capsule
clearances, leaves, RMPflow algebra). Nothing here imports the rest of the package."""
