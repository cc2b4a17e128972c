"""A short training example (not a test): evolution strategies (Salimans et al. 2017, plain
NumPy, no RL library) learn uav1's tracking law in hover8, where uav1 is the pinned vehicle
the other seven follow through their own Rust consensus software.

The policy is linear in what uav1 observes of the leader: a = K_x (x0 + Δ − x) + K_v (v0 − v)
+ a0, per axis (9 parameters, starting at zero: uav1 does nothing). Every iteration flies a
population of perturbed policies in parallel in Rust (VecWorld) for a 10 s episode and moves
the parameters toward the better ones (centred-rank fitness shaping). The return, minus
uav1's distance from its slot summed over the 1000 ticks, rises from about -2,500 (uav1 sits on
the ground while the leader climbs) to about -200 in a dozen iterations, some 20 s on 2 cores;
the learned gains approach the hand-tuned consensus gains (k_x 1.5, k_v 1.6).

    python python/examples/train_es.py [--iters 40]
"""
import argparse
import os
import time

import numpy as np

from skein import VecWorld

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
HOVER8 = os.path.join(ROOT, "scenarios", "demo", "hover8.toml")

ap = argparse.ArgumentParser()
ap.add_argument("--iters", type=int, default=40)
ap.add_argument("--pop", type=int, default=8, help="antithetic pairs per iteration")
ap.add_argument("--sigma", type=float, default=0.5)
ap.add_argument("--lr", type=float, default=0.5)
args = ap.parse_args()

n = 2 * args.pop
vec = VecWorld(HOVER8, n, "acceleration", ["uav1"], 0, 10.0)
low, high = vec.action_bounds()
theta = np.zeros(9)  # K_x (3), K_v (3), a0 (3)
rng = np.random.default_rng(0)


def episode_returns(params: np.ndarray, seed: int) -> np.ndarray:
    obs = vec.reset(seed)[:, 0, :]
    ret = np.zeros(n)
    for _ in range(1000):
        x, v, off = obs[:, 0:3], obs[:, 3:6], obs[:, 14:17]
        x0, v0 = obs[:, -9:-6], obs[:, -6:-3]  # the leader block: pos, vel (acc last)
        a = params[:, 0:3] * (x0 + off - x) + params[:, 3:6] * (v0 - v) + params[:, 6:9]
        obs, rew, term, trunc = vec.step(np.clip(a, low, high)[:, None, :])
        obs = obs[:, 0, :]
        ret += rew[:, 0]
    return ret


t0 = time.time()
for it in range(args.iters):
    eps = rng.standard_normal((args.pop, 9))
    params = theta + args.sigma * np.concatenate([eps, -eps])
    ret = episode_returns(params, seed=it)
    # centred ranks (fitness shaping): robust to the huge return gap between climbing and not
    ranks = np.empty(n)
    ranks[np.argsort(ret)] = np.linspace(-0.5, 0.5, n)
    theta += args.lr * ((ranks[: args.pop] - ranks[args.pop:]) @ eps) / args.pop / args.sigma
    mean = episode_returns(np.tile(theta, (n, 1)), seed=10_000 + it).mean()
    print(f"iter {it:3d}  {time.time() - t0:6.1f} s  return of the mean policy {mean:10.1f}  "
          f"K_x {np.round(theta[0:3], 2)}  K_v {np.round(theta[3:6], 2)}")
