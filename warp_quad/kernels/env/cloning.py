"""Copy worlds into planning worlds (planning world p clones source world p // copies), and the planner's returns.

`clone_rows` copies one array's per-world rows: any array laid out world by world (the per-world state structs'
fields, the simulator's joint and body state, the solver's warm start, the per-world model parameters) is one
launch on its flat view, so the env clones every field of its state structs without naming them.
`start_returns` and `accumulate_return` sum each planning world's reward R over the steps before its episode ends.
"""

from typing import Any

import warp as wp


@wp.kernel
def clone_rows(
    copies: int,
    row: int,  # entries per world
    src: wp.array(dtype=Any),  # flat, world-major
    dst: wp.array(dtype=Any),  # flat, world-major; one thread per entry of the rows written
):
    i = wp.tid()
    p = i // row
    dst[i] = src[(p // copies) * row + i - p * row]


# every dtype a world's rows hold: compiled with the module, never at a launch (which may sit inside a capture)
for _dtype in (float, int, bool, wp.vec3, wp.mat33, wp.transform, wp.spatial_vector):
    wp.overload(clone_rows, {"src": wp.array(dtype=_dtype), "dst": wp.array(dtype=_dtype)})


@wp.kernel
def start_returns(alive: wp.array(dtype=int), total: wp.array(dtype=float)):
    p = wp.tid()
    alive[p] = 1
    total[p] = 0.0


@wp.kernel
def accumulate_return(
    reward: wp.array2d(dtype=float),  # [P, 4] per-leg rewards; their sum is the paper's R
    done: wp.array(dtype=bool),  # [P] the episode ended this step (the env resets the world)
    alive: wp.array(dtype=int),  # [P] in/out: 1 until the world's episode ends
    total: wp.array(dtype=float),  # [P] in/out: return over the horizon
):
    p = wp.tid()
    if alive[p] == 0:
        return
    total[p] = total[p] + reward[p, 0] + reward[p, 1] + reward[p, 2] + reward[p, 3]
    if done[p]:
        alive[p] = 0
