"""Skein from Python.

- ``skein.env.parallel_env(scenario, ...)``: a PettingZoo ``ParallelEnv`` over the in-process
  world, where each agent observes only what its graph edges deliver (lossy, delayed, seeded);
- ``skein.env.SingleAgentEnv`` and ``skein.env.VectorEnv``: Gymnasium forms, the vector one
  stepping many worlds in parallel in Rust;
- ``skein.Agent(run_dir, id).run(update)``: Python flight software as a real agent process of
  a distributed run started with ``skein run scenario.toml --external id``.
"""

from ._skein import VecWorld, World
from .agent import Agent

__all__ = ["Agent", "World", "VecWorld", "env"]
__version__ = "0.1.0"
