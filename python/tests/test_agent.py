"""Python flight software in a distributed run: uav3 of hover8 flown by the 30-line consensus
law of examples/consensus_uav3.py, over zenoh, beside seven Rust agents."""

import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

from conftest import ROOT, scenario

EXAMPLE = ROOT / "python" / "examples" / "consensus_uav3.py"


def launch(skein_bin, out: Path, *extra):
    return subprocess.Popen(
        [skein_bin, "run", scenario("demo/hover8.toml"), "--external", "uav3", "--out", str(out),
         "--no-plots", *extra],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def python_agent(out: Path):
    return subprocess.Popen([sys.executable, str(EXAMPLE), str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def test_python_uav3_flies_hover8_and_passes(skein_bin, tmp_path):
    out = tmp_path / "run"
    run = launch(skein_bin, out)
    agent = python_agent(out)
    log, _ = run.communicate(timeout=600)
    alog, _ = agent.communicate(timeout=60)
    assert run.returncode == 0, log + alog
    assert agent.returncode == 0 and "finished" in alog, alog
    summary = tomllib.loads((out / "summary.toml").read_text())
    assert summary["pass"] is True, log
    events = (out / "events.log").read_text()
    assert "agent_joined uav3" in events or "uav3" in events
    assert "agent_lost" not in events, events


def test_python_agent_killed_is_detected(skein_bin, tmp_path):
    out = tmp_path / "run"
    run = launch(skein_bin, out)
    agent = python_agent(out)
    events = out / "events.log"
    deadline = time.monotonic() + 120
    while not (events.exists() and "run_started" in events.read_text()):
        assert time.monotonic() < deadline, "the run never started"
        assert run.poll() is None, run.stdout.read()
        time.sleep(0.05)
    time.sleep(1.0)
    assert agent.poll() is None, agent.stdout.read()
    t_kill = time.time() * 1000.0
    os.kill(agent.pid, signal.SIGKILL)
    agent.wait(timeout=10)
    log, _ = run.communicate(timeout=600)
    text = events.read_text()
    lost = [ln for ln in text.splitlines() if ln.split()[2:4] == ["agent_lost", "uav3"]]
    assert len(lost) == 1, text
    # the same bound as a Rust agent's (tests/faults.rs): liveliness notices within 50 ms
    wall = float(lost[0].split()[1].split("=")[1])
    print(f"detection latency {wall - t_kill:.0f} ms")
    assert 0 <= wall - t_kill < 50, (wall - t_kill, text)
    # the rest flew on to the end, and the outputs are whole
    assert "world_finished" in text or (out / "summary.toml").exists(), log
    metrics = (out / "metrics.csv").read_text().splitlines()
    assert len(metrics) > 100
    assert (out / "summary.toml").exists(), log


def test_python_agent_in_a_secure_run(skein_bin, tmp_path):
    """--secure: the Python agent authenticates with the zenoh user the launcher wrote for it
    and tags its commands with its key; the world accepts every command."""
    out = tmp_path / "run"
    run = launch(skein_bin, out, "--secure", "--duration", "60")
    agent = python_agent(out)
    log, _ = run.communicate(timeout=600)
    alog, _ = agent.communicate(timeout=60)
    assert agent.returncode == 0 and "finished" in alog, alog
    assert (out / "external" / "uav3.toml").stat().st_mode & 0o077 == 0
    summary = tomllib.loads((out / "summary.toml").read_text())
    assert summary["metrics"]["commands_rejected"] == 0, log
    assert summary["pass"] is True, log


def test_env_world_is_the_inprocess_run(skein_bin, tmp_path):
    """One code path: a World with no agent flown by Python is `skein run --inproc`, bit for
    bit (metrics.csv prints every float in its shortest round-trip form)."""
    import csv

    import numpy as np

    from skein import World

    out = tmp_path / "inproc"
    subprocess.run([skein_bin, "run", scenario("demo/hover8.toml"), "--inproc", "--duration",
                    "5", "--out", str(out), "--no-plots", "--no-recording"],
                   capture_output=True)  # 5 s of a 90 s mission fails its criteria: exit 1
    rows = list(csv.DictReader(open(out / "metrics.csv")))
    last = rows[-1]
    k = int(last["tick"])
    w = World(scenario("demo/hover8.toml"), "acceleration", [], None, 5.0)
    for _ in range(k):
        w.step([])
    s = w.state()
    for i in range(8):
        got = s[13 * i:13 * i + 6]
        want = np.array([float(last[f"uav{i + 1}.{c}"]) for c in ("x", "y", "z", "vx", "vy", "vz")])
        assert np.array_equal(got, want), (i, got, want)
