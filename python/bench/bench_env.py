"""Environment speed, measured (not a test): python python/bench/bench_env.py

1. parallel_env over hover8 with all 8 vehicles flown by Python: environment steps per
   second (one step = one 10 ms control tick of the whole world), through the PettingZoo
   dict API, actions from a fixed array (the policy's cost is not counted).
2. VecWorld: vehicle-steps per second, hover8 worlds stepped in parallel in Rust, one
   thread per core, uav1 flown by Python and the other seven by their own Rust software.
3. The Rust in-process tick alone (World with no Python-flown agent), for the ratio, and the
   same in one process per core at once: the most this machine's cores give together (on
   these VMs two busy vCPUs run at ~1.5x one, not 2x), the ceiling for the vector form.
"""

import argparse
import os
import time

import numpy as np

from skein import VecWorld, World
from skein.env import parallel_env

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
HOVER8 = os.path.join(ROOT, "scenarios", "demo", "hover8.toml")


def bench_parallel(steps: int) -> float:
    env = parallel_env(HOVER8, duration=steps * 0.01 + 1.0)
    env.reset(seed=1)
    acts = {a: np.zeros(3) for a in env.possible_agents}
    for _ in range(200):
        env.step(acts)
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(acts)
    return steps / (time.perf_counter() - t0)


def bench_rust_only(steps: int) -> float:
    w = World(HOVER8, "acceleration", [], 1, steps * 0.01 + 1.0)
    for _ in range(200):
        w.step([])
    t0 = time.perf_counter()
    for _ in range(steps):
        w.step([])
    return steps / (time.perf_counter() - t0)


def bench_vector(num_envs: int, steps: int, threads: int) -> float:
    vec = VecWorld(HOVER8, num_envs, "acceleration", ["uav1"], 0, steps * 0.01 + 1.0, threads)
    vec.reset(0)
    acts = np.zeros((num_envs, 1, 3))
    for _ in range(20):
        vec.step(acts)
    t0 = time.perf_counter()
    for _ in range(steps):
        vec.step(acts)
    return num_envs * 8 * steps / (time.perf_counter() - t0)


def bench_rust_all_cores(steps: int, cores: int) -> float:
    import multiprocessing as mp

    with mp.get_context("spawn").Pool(cores) as pool:
        return sum(pool.map(bench_rust_only, [steps] * cores))


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--num-envs", type=int, default=64)
    ap.add_argument("--vec-steps", type=int, default=500)
    a = ap.parse_args()
    cores = os.cpu_count()
    rust = bench_rust_only(a.steps)
    par = bench_parallel(a.steps)
    print(f"parallel_env hover8, 8 agents flown by Python: {par:,.0f} steps/s "
          f"({par * 0.01:,.0f}x real time; {1e6 / par:.1f} us/step)")
    print(f"  the same world with every agent on its Rust software: {rust:,.0f} ticks/s "
          f"({1e6 / rust:.1f} us/tick); the Python layer costs {1e6 / par - 1e6 / rust:.1f} us/step")
    both = bench_rust_all_cores(a.steps, cores)
    print(f"  {cores} processes of it at once: {both:,.0f} ticks/s together "
          f"({both / rust:.2f}x one): a ceiling of {both * 8:,.0f} vehicle-steps/s")
    for th in sorted({1, cores}):
        v = bench_vector(a.num_envs, a.vec_steps, th)
        print(f"VecWorld {a.num_envs} x hover8 on {th} thread(s): {v:,.0f} vehicle-steps/s "
              f"({v / 8:,.0f} world-steps/s)")
