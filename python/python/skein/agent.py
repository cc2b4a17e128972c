"""Python flight software that joins a distributed run as a real agent process."""

from __future__ import annotations

import os
import time
from typing import Any, Callable, Optional, Sequence

import numpy as np

from . import _skein

Update = Callable[[dict, list, Optional[dict]], Sequence[float]]


class Agent:
    """Agent ``agent_id`` of the distributed run in ``run_dir``.

    Start the run with ``skein run scenario.toml --external <id> --out <run_dir>``; the
    launcher starts everything else and the world waits for this agent. ``run(update)`` joins
    over zenoh with the Rust codec (postcard on the wire; ``--secure`` credentials and command
    keys apply) and calls ``update(state, shares, leader)`` once per tick until the run ends.

    - ``state``: dict with ``t``, ``tick``, ``phase``, ``pos``, ``vel`` (NED), ``quat``
      (w, x, y, z), ``omega`` (body FRD), ``agl``;
    - ``shares``: the in-neighbours heard this tick, dicts with ``agent``, ``index``,
      ``tick``, ``pos``, ``vel``;
    - ``leader``: ``None``, or when this agent is pinned a dict with ``t``, ``pos``, ``vel``,
      ``acc``.

    ``update`` returns the action: with ``action="acceleration"`` the commanded acceleration
    (NED, m/s²) that the vehicle's own SE(3) control and allocation fly. ``self.info`` holds
    what the agent knows from its own parameter set: gains, and per phase its in-neighbours,
    pinning gain and the formation offsets.
    """

    def __init__(self, run_dir: str | os.PathLike, agent_id: str, action: str = "acceleration",
                 wait: float = 60.0):
        self.run_dir = os.fspath(run_dir)
        self.id = agent_id
        self.action = action
        run_toml = os.path.join(self.run_dir, "run.toml")
        deadline = time.monotonic() + wait
        while not os.path.exists(run_toml):
            if time.monotonic() > deadline:
                raise TimeoutError(f"{run_toml} did not appear within {wait} s: is the run started?")
            time.sleep(0.05)
        self.info: dict[str, Any] = _skein.agent_info(self.run_dir, agent_id)
        self.index: int = self.info["index"]

    def offsets(self, phase: int) -> np.ndarray:
        """Every vehicle's formation offset Δ_0j in ``phase`` (n × 3, NED, m)."""
        phases = self.info["phases"]
        return np.asarray(phases[min(phase, len(phases) - 1)]["offsets"], dtype=float)

    def neighbours(self, phase: int) -> list[tuple[str, float]]:
        """In-neighbours (id, weight a_ij) in ``phase``."""
        phases = self.info["phases"]
        return phases[min(phase, len(phases) - 1)]["neighbours"]

    def pin(self, phase: int) -> float:
        """Pinning gain g_i in ``phase`` (0: not pinned)."""
        phases = self.info["phases"]
        return phases[min(phase, len(phases) - 1)]["pin"]

    def run(self, update: Update) -> str:
        """Fly until the world ends the run: "finished", "world_lost" or "no_world"."""
        return _skein.run_agent(self.run_dir, self.id, update, self.action)
