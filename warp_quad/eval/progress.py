"""A progress bar for rollouts in control steps (tqdm on stderr): evaluate and play show it, --no-progress hides it."""

from __future__ import annotations


class StepProgress:
    """Counts control steps towards ``total``; a rollout that ends early is moved on with ``skip_to``."""

    def __init__(self, total: int, desc: str, enabled: bool = True, unit: str = "step"):
        from tqdm import tqdm

        self.bar = tqdm(total=int(total), desc=desc, unit=unit, dynamic_ncols=True, disable=not enabled, leave=False)

    def step(self, count: int = 1) -> None:
        self.bar.update(count)

    def skip_to(self, position: int) -> None:
        self.bar.update(max(0, int(position) - self.bar.n))

    def note(self, **values) -> None:
        self.bar.set_postfix(values, refresh=False)

    def close(self) -> None:
        self.bar.close()

    def __enter__(self) -> StepProgress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
