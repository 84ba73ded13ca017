"""World p of one env becomes a copy of world p // copies of another built from the same EnvConfig (bar the number
of worlds): the state that decides its next steps, or the per-world model parameters that construction randomises.

`clone_state` copies the simulator state (joint and body state, the solver's warm start) and every field of the
per-world state structs, one `clone_rows` launch per array (the step counter, shared by all worlds, stays): it
only launches kernels, so it can sit inside a captured graph. `clone_model` changes model parameters
and tells the solver on the host, so it never runs inside a rollout.
"""

from __future__ import annotations

import newton
import warp as wp

from warp_quad.env.model import solver_warm_start
from warp_quad.kernels.env.cloning import clone_rows

MODEL_FLAGS = newton.ModelFlags.BODY_INERTIAL_PROPERTIES | newton.ModelFlags.SHAPE_PROPERTIES
SIM_STATE = ("joint_q", "joint_qd", "body_q", "body_qd")
MODEL_PARAMETERS = ("body_mass", "body_inv_mass", "body_inertia", "body_inv_inertia", "body_com", "shape_material_mu")


def check_pair(source, dst, copies: int) -> None:
    if dst.num_envs != source.num_envs * copies:
        raise ValueError(f"the cloning env has {dst.num_envs} worlds, expected {source.num_envs} x {copies}")
    if source.layout.coords_per_world != dst.layout.coords_per_world:
        raise ValueError("the two envs hold different robots")


def clone_state(source, dst, copies: int) -> None:
    device, n = dst.wp_device, dst.num_envs
    rows = {
        "joint_q": dst.layout.coords_per_world,
        "joint_qd": dst.layout.dofs_per_world,
        "body_q": dst.layout.bodies_per_world,
        "body_qd": dst.layout.bodies_per_world,
    }
    for name in SIM_STATE:
        _launch(getattr(source.state_0, name), getattr(dst.state_0, name), copies, n, rows[name], device)
    pairs = [(solver_warm_start(source.solver), solver_warm_start(dst.solver))]
    pairs += [(array, dst.buffers.world_state()[name]) for name, array in source.buffers.world_state().items()]
    for src_array, dst_array in pairs:  # [N, ...]: a row is everything after the world index
        _launch(src_array, dst_array, copies, n, src_array.size // src_array.shape[0], device)


def clone_model(source, dst, copies: int) -> None:
    L, device, n = dst.layout, dst.wp_device, dst.num_envs
    for name in MODEL_PARAMETERS:
        # robot shapes are laid out world by world (the ground plane comes after every world)
        row = L.shapes_per_world if name.startswith("shape_") else L.bodies_per_world
        _launch(getattr(source.model, name), getattr(dst.model, name), copies, n, row, device)
    dst.solver.notify_model_changed(MODEL_FLAGS)


def _launch(src: wp.array, dst: wp.array, copies: int, worlds: int, row: int, device) -> None:
    """The first `worlds` rows of `row` entries of world-major `dst` (global entities after them stay)."""
    wp.launch(clone_rows, dim=worlds * row, inputs=[copies, row, src.flatten(), dst.flatten()], device=device)
