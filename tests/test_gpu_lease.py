"""tools/gpu_lease.sh: the lease's two commands refuse what they cannot do with one line and exit status 2."""

import subprocess
from pathlib import Path

SCRIPT = Path(__file__).resolve().parent.parent / "tools" / "gpu_lease.sh"


def run(*args, env_root: Path, **settings: str) -> subprocess.CompletedProcess:
    env = {"PATH": "/usr/bin:/bin", "HOME": str(env_root), "LEASE_ROOT": str(env_root / "wq"), **settings}
    return subprocess.run(["bash", str(SCRIPT), *args], capture_output=True, text=True, env=env, timeout=60)


def test_an_unknown_stage_exits_2_naming_the_stages(tmp_path):
    result = run("begin", env_root=tmp_path)
    assert result.returncode == 2
    assert result.stderr.strip() == "gpu_lease.sh: unknown stage 'begin' (start, poll, settings)"


def test_poll_before_start_exits_2_and_creates_nothing(tmp_path):
    result = run("poll", env_root=tmp_path)
    assert result.returncode == 2
    assert "run start first" in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "wq").exists()


def test_start_refuses_while_a_lease_runs_and_keeps_its_files(tmp_path):
    runs = tmp_path / "wq" / "runs" / "gpu_session"
    runs.mkdir(parents=True)
    sleeper = subprocess.Popen(["sleep", "30"])
    try:
        (runs / "lease.pid").write_text(f"{sleeper.pid}\n")
        (runs / "lease.log").write_text("earlier work\n")
        result = run("start", env_root=tmp_path)
        assert result.returncode == 2
        assert "already running" in result.stderr
        assert (runs / "lease.log").read_text() == "earlier work\n"
    finally:
        sleeper.kill()
        sleeper.wait()


def test_settings_show_the_full_lease_and_the_short_one_without_starting_anything(tmp_path):
    full = run("settings", env_root=tmp_path)
    assert full.returncode == 0, full.stderr
    assert "bench train: 4096 worlds (ours,mappo,ppo); larger: 8192,16384,32768" in full.stdout
    assert "bench env: 4096,16384;" in full.stdout  # the sizes the env-step target names
    assert "sweep at 4096 worlds: none" in full.stdout  # no learner setting left to time
    assert "every new run with: no overrides" in full.stdout  # the graphed update is the default now
    # no probes by default: the queue evaluates the MPC cells, and the last probes (2026-12-25) left none to try
    assert "CUDA tests 400 s; MPC probes: none" in full.stdout
    probed = run("settings", env_root=tmp_path, MPC_PROBES="walk1 k512 samples=512")
    assert "MPC probes: walk1 k512 samples=512" in probed.stdout
    short = run("settings", env_root=tmp_path, SHORT="1")
    assert short.returncode == 0, short.stderr
    assert "bench train: 4096 worlds (ours); larger: none" in short.stdout
    assert "bench env: 4096;" in short.stdout  # the regression check every lease starts with
    assert "CUDA tests 0 s; MPC probes: none" in short.stdout
    assert "queue: 8192 worlds on cuda:0" in short.stdout
    assert not (tmp_path / "wq").exists()


def test_restore_goes_through_the_committed_leases_by_date_a_second_lease_that_day_last(tmp_path):
    for name in ("gpu_h200_2026-12-24b", "gpu_h100_2026-12-24", "gpu_h200_2026-12-21", "cpu_check_2026-12-25"):
        (tmp_path / "results" / name).mkdir(parents=True)
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path), "LEASE_ROOT": str(tmp_path / "wq"), "LANG": "en_US.UTF-8"}
    result = subprocess.run(
        ["bash", str(SCRIPT), "settings"], capture_output=True, text=True, env=env, cwd=tmp_path, timeout=60
    )
    assert result.returncode == 0, result.stderr
    restored = result.stdout.split("restored from: ")[1].split("\n")[0].split()
    assert restored == ["results/gpu_h200_2026-12-21", "results/gpu_h100_2026-12-24", "results/gpu_h200_2026-12-24b"]
