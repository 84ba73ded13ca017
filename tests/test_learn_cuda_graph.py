"""learn/cuda_graph.py's control flow (eager warm-up, one capture, replays), on the CPU with torch.cuda stubbed:
the graphed policy step and the graphed update both rely on it, and only a GPU runs them for real."""

import contextlib

import pytest

from warp_quad.learn import cuda_graph


class FakeStream:
    def wait_stream(self, other):
        pass


class FakeGraph:
    replays = 0

    def replay(self):
        FakeGraph.replays += 1


class Output:
    def __init__(self):
        self.recorded = []

    def record_stream(self, stream):
        self.recorded.append(stream)


@pytest.fixture
def stubbed_cuda(monkeypatch):
    state = {"capturing": False}

    @contextlib.contextmanager
    def graph(g, stream=None):
        state["capturing"] = True
        yield
        state["capturing"] = False

    main = FakeStream()
    monkeypatch.setattr(cuda_graph.torch.cuda, "Stream", lambda device=None: FakeStream())
    monkeypatch.setattr(cuda_graph.torch.cuda, "current_stream", lambda device=None: main)
    monkeypatch.setattr(cuda_graph.torch.cuda, "stream", lambda s: contextlib.nullcontext())
    monkeypatch.setattr(cuda_graph.torch.cuda, "graph", graph)
    monkeypatch.setattr(cuda_graph.torch.cuda, "CUDAGraph", FakeGraph)
    FakeGraph.replays = 0
    return state, main


def test_warm_up_steps_run_eagerly_then_one_capture_is_replayed(stubbed_cuda):
    state, main = stubbed_cuda
    calls, before = [], []

    def body():
        calls.append("captured" if state["capturing"] else "eager")
        return {"loss": Output()}

    step = cuda_graph.WarmedUpGraph("cuda:0")
    results = [step.run(body, before=lambda: before.append(len(calls))) for _ in range(7)]
    assert calls == ["eager"] * cuda_graph.WARMUP + ["captured"]  # the body runs 3 times, is captured once, no more
    assert before == [0, 1, 2, 3]  # ahead of every eager or captured body, never ahead of a replay
    assert FakeGraph.replays == 7 - cuda_graph.WARMUP  # the capture's own step replays, then every later one
    assert step.graph is not None and all(r is step.outputs for r in results[cuda_graph.WARMUP :])
    assert all(r["loss"].recorded == [main] for r in results[: cuda_graph.WARMUP])  # eager outputs kept for main


def test_tuple_outputs_with_a_missing_head_are_kept_too(stubbed_cuda):
    step = cuda_graph.WarmedUpGraph("cuda:0")
    choice, action = step.run(lambda: (None, Output()))  # mappo and ppo have no choice head
    assert choice is None and action.recorded
