"""PettingZoo and Gymnasium environments over Skein's in-process world.

Each agent observes only what its flight software would receive: its own sensed state (its
estimate, on on-board sensors), the shares of its in-neighbours as the graph's links delivered
them this tick (loss and delay included, seeded), and the leader when it is pinned; plus its
own mission parameters (its formation offset, its edge weights). The layout is in the
``World`` docstring of ``python/src/env.rs`` and in the README.

A step is one control tick (``World.dt``, 10 ms in the shipped scenarios) of the whole world:
physics, wind and every vehicle not flown by Python, which runs its own Rust flight software.
"""

from __future__ import annotations

import os
from typing import Any, Callable, Optional, Sequence

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from ._skein import VecWorld, World

#: ``reward(agent, obs, action, info) -> float``; ``info["formation_error"]`` is the agent's
#: distance from its slot (m), ``info["end"]`` why its episode ended (or None).
RewardFn = Callable[[str, np.ndarray, np.ndarray, dict], float]

_SEED_MAX = 2**63 - 1


def _spaces(world: World) -> tuple[dict, dict]:
    obs, act = {}, {}
    for c, a in enumerate(world.controlled):
        n = world.obs_dim(c)
        obs[a] = spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float64)
        low, high = world.action_bounds(c)
        act[a] = spaces.Box(low, high, dtype=np.float64)
    return obs, act


class SkeinParallelEnv(ParallelEnv):
    """A PettingZoo ``ParallelEnv``: ``possible_agents`` are the vehicles flown by Python
    (``agents=None``: every vehicle of the topology), each with its own spaces."""

    metadata = {"name": "skein_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(self, scenario: str | os.PathLike, action: str = "acceleration",
                 agents: Optional[Sequence[str]] = None, reward: Optional[RewardFn] = None,
                 duration: Optional[float] = None, render_mode: Optional[str] = None):
        self.render_mode = render_mode
        self._world = World(os.fspath(scenario), action,
                            list(agents) if agents is not None else None, None, duration)
        self.possible_agents = list(self._world.controlled)
        self._obs_spaces, self._act_spaces = _spaces(self._world)
        self._reward = reward
        self._np_random: Optional[np.random.Generator] = None
        self.agents: list[str] = []
        self.state_space = spaces.Box(-np.inf, np.inf, shape=(self._world.state_dim,),
                                      dtype=np.float64)
        self._zero = {a: np.zeros(s.shape, dtype=np.float64) for a, s in self._act_spaces.items()}

    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self._act_spaces[agent]

    @property
    def world(self) -> World:
        return self._world

    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        # reset(seed=s) flies the world with seed s, the run `skein run --inproc --seed s`
        # flies; reset() draws the next world seed from the seeded generator.
        if seed is not None or self._np_random is None:
            self._np_random, _ = seeding.np_random(seed)
        world_seed = seed if seed is not None else int(self._np_random.integers(0, _SEED_MAX))
        self._world.reset(world_seed)
        self.agents = list(self.possible_agents)
        obs = dict(zip(self.possible_agents, self._world.observe()))
        return obs, {a: {"seed": world_seed} for a in self.agents}

    def step(self, actions: dict[str, Any]):
        acts = []
        for a in self.possible_agents:
            if a in self.agents and a in actions:
                acts.append(np.ascontiguousarray(actions[a], dtype=np.float64).reshape(-1))
            else:
                acts.append(self._zero[a])
        all_obs, rewards, ended, truncated = self._world.step(acts)
        obs, rew, term, trunc, infos = {}, {}, {}, {}, {}
        t = self._world.t
        for c, a in enumerate(self.possible_agents):
            if a not in self.agents:
                continue
            obs[a] = all_obs[c]
            info = {"end": ended[c], "t": t, "formation_error": -float(rewards[c])}
            rew[a] = float(self._reward(a, all_obs[c], acts[c], info)) if self._reward \
                else float(rewards[c])
            term[a] = ended[c] is not None
            trunc[a] = bool(truncated) and not term[a]
            infos[a] = info
        self.agents = [a for a in self.agents if not (term[a] or trunc[a])]
        return obs, rew, term, trunc, infos

    def state(self) -> np.ndarray:
        """The global truth: per vehicle pos, vel, quat, body rates; the leader's pos, vel,
        acc; the time."""
        return self._world.state()

    def render(self):
        return None

    def close(self):
        pass


def parallel_env(scenario: str | os.PathLike, action: str = "acceleration",
                 agents: Optional[Sequence[str]] = None, reward: Optional[RewardFn] = None,
                 duration: Optional[float] = None, render_mode: Optional[str] = None
                 ) -> SkeinParallelEnv:
    """The PettingZoo environment of ``scenario``.

    - ``action``: ``"acceleration"`` (NED m/s², through the vehicle's own SE(3) control and
      allocation), ``"thrust_rates"`` (N and body rad/s) or ``"rotors"`` (rpm). An airship
      always takes its 12 actuators.
    - ``agents``: the vehicles flown by Python (default: all); the rest fly their own Rust
      flight software in the same world.
    - ``reward``: a callable, else minus each agent's distance from its formation slot (m).
    - An agent terminates on a crash (diverged or flipped), a collision (centres within two
      arm lengths) or a terrain strike; every agent truncates at the scenario's duration.
    """
    return SkeinParallelEnv(scenario, action, agents, reward, duration, render_mode)


class SingleAgentEnv(gymnasium.Env):
    """Gymnasium form: Python flies ``agent``; every other vehicle flies its own Rust flight
    software in the same world."""

    metadata = {"render_modes": []}

    def __init__(self, scenario: str | os.PathLike, agent: str, action: str = "acceleration",
                 reward: Optional[RewardFn] = None, duration: Optional[float] = None,
                 render_mode: Optional[str] = None):
        self.render_mode = render_mode
        self._world = World(os.fspath(scenario), action, [agent], None, duration)
        self.agent = agent
        obs, act = _spaces(self._world)
        self.observation_space = obs[agent]
        self.action_space = act[agent]
        self._reward = reward

    @property
    def world(self) -> World:
        return self._world

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        world_seed = seed if seed is not None else int(self.np_random.integers(0, _SEED_MAX))
        self._world.reset(world_seed)
        return self._world.observe()[0], {"seed": world_seed}

    def step(self, action):
        a = np.ascontiguousarray(action, dtype=np.float64).reshape(-1)
        all_obs, rewards, ended, truncated = self._world.step([a])
        obs = all_obs[0]
        info = {"end": ended[0], "t": self._world.t, "formation_error": -float(rewards[0])}
        r = float(self._reward(self.agent, obs, a, info)) if self._reward else float(rewards[0])
        terminated = ended[0] is not None
        return obs, r, terminated, bool(truncated) and not terminated, info


class VectorEnv(gymnasium.vector.VectorEnv):
    """``num_envs`` copies of :class:`SingleAgentEnv`, stepped in parallel in Rust (one
    thread per core, the GIL released), with gymnasium's next-step autoreset."""

    metadata = {"autoreset_mode": gymnasium.vector.AutoresetMode.NEXT_STEP}

    def __init__(self, scenario: str | os.PathLike, agent: str, num_envs: int,
                 action: str = "acceleration", duration: Optional[float] = None,
                 threads: Optional[int] = None):
        self._vec = VecWorld(os.fspath(scenario), num_envs, action, [agent], 0, duration,
                             threads)
        self.num_envs = num_envs
        self.single_observation_space = spaces.Box(-np.inf, np.inf, shape=(self._vec.obs_dim,),
                                                   dtype=np.float64)
        low, high = self._vec.action_bounds()
        self.single_action_space = spaces.Box(low, high, dtype=np.float64)
        self.observation_space = gymnasium.vector.utils.batch_space(
            self.single_observation_space, num_envs)
        self.action_space = gymnasium.vector.utils.batch_space(self.single_action_space,
                                                                num_envs)

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1)[0])
        obs = self._vec.reset(int(seed))
        return obs[:, 0, :], {}

    def step(self, actions):
        a = np.ascontiguousarray(actions, dtype=np.float64).reshape(self.num_envs, 1, -1)
        obs, rew, term, trunc = self._vec.step(a)
        return obs[:, 0, :], rew[:, 0], term[:, 0], trunc & ~term[:, 0], {}
