"""Clone evaluated robots into planning worlds: planning world p of a `copies`-fold planning env is a copy of
evaluated world p // copies.

Both envs must be built from the same EnvConfig (bar the number of worlds). The copies are the env's own
(`QuadrupedEnv.clone_worlds_from`, `clone_model_from`): `clone_state` only launches kernels, so it can sit inside a
captured graph; `clone_model` changes model parameters and tells the solver on the host: it runs when the evaluated
env's model parameters change (a new evaluation batch), never inside a rollout.
"""

from __future__ import annotations

from warp_quad.env.cloning import check_pair


class WorldCloner:
    def __init__(self, source, planning, copies: int):
        check_pair(source, planning, copies)
        self.source, self.planning, self.copies = source, planning, copies

    def clone_state(self) -> None:
        self.planning.clone_worlds_from(self.source, self.copies)

    def clone_model(self) -> None:
        self.planning.clone_model_from(self.source, self.copies)
