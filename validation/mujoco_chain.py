#!/usr/bin/env python3
"""Cross-check of Skein's N-link cable model against MuJoCo (issue 20).

The same chain in both: a fixed support, 10 links of 0.1 m on ball joints, each link's
0.005 kg at its centre (negligible inertia), an end mass welded at the last link's end, no
contacts, damping or armature; RK4 in both.

  case a: 0.5 kg end mass, released straight at 30 deg from the vertical, at rest;
  case b: 0.05 kg end mass, the straight cable turning at 2 rad/s about the vertical.

Skein's side is `skein chain --case ... --integrator ... --h ...` (NED, z down); MuJoCo's is
built here (z up): a Skein point (x, y, z) is MuJoCo's (x, -y, -z). Prints the largest
free-end position difference and the energy drift of each, and exits 1 when the position
difference exceeds --tol.

    python validation/mujoco_chain.py --skein target/release/skein --case a --duration 2
"""

import argparse
import math
import subprocess
import sys

import mujoco
import numpy as np

G = 9.80665
N, L, M_LINK = 10, 0.1, 0.005


def mjcf(end_mass, h):
    d = (math.sin(math.radians(30.0)), 0.0, -math.cos(math.radians(30.0)))
    step = " ".join(f"{L * c:.17g}" for c in d)
    half = " ".join(f"{0.5 * L * c:.17g}" for c in d)
    inner = (f'<body pos="{step}"><inertial pos="0 0 0" mass="{end_mass}" '
             f'diaginertia="1e-12 1e-12 1e-12"/></body>')
    for k in range(N):
        pos = "0 0 0" if k == N - 1 else step
        inner = (f'<body pos="{pos}"><joint type="ball" damping="0" armature="0"/>'
                 f'<inertial pos="{half}" mass="{M_LINK}" diaginertia="1e-12 1e-12 1e-12"/>'
                 f'{inner}</body>')
    return (f'<mujoco><option timestep="{h}" integrator="RK4" gravity="0 0 {-G}">'
            f'<flag contact="disable"/></option><worldbody>{inner}</worldbody></mujoco>')


def mujoco_run(case, h, duration, every_t):
    end_mass, spin = (0.5, 0.0) if case == "a" else (0.05, 2.0)
    model = mujoco.MjModel.from_xml_string(mjcf(end_mass, h))
    data = mujoco.MjData(model)
    # The whole straight chain turning at `spin` about the vertical: the root joint turns,
    # the rest move with it. Skein's +z (down) rotation is MuJoCo's −z.
    data.qvel[0:3] = [0.0, 0.0, spin]
    mujoco.mj_forward(model, data)
    tip = model.nbody - 1
    out = []
    steps = int(round(duration / h))
    stride = max(1, int(round(every_t / h)))
    def sample(t):
        p = data.xpos[tip]
        e = data.energy[0] + data.energy[1] if model.opt.enableflags else float("nan")
        out.append((t, p[0], -p[1], -p[2], e))
    sample(0.0)
    for k in range(1, steps + 1):
        mujoco.mj_step(model, data)
        if k % stride == 0:
            sample(k * h)
    return np.array(out)


def skein_run(skein, case, integrator, h, duration, every_t):
    every = max(1, int(round(every_t / h)))
    txt = subprocess.run(
        [skein, "chain", "--case", case, "--integrator", integrator, "--h", repr(h),
         "--duration", repr(duration), "--every", str(every)],
        check=True, capture_output=True, text=True).stdout
    rows = [list(map(float, l.split(","))) for l in txt.strip().splitlines()[1:]]
    return np.array(rows)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skein", required=True)
    ap.add_argument("--case", default="a", choices=["a", "b"])
    ap.add_argument("--duration", type=float, default=2.0)
    ap.add_argument("--skein-h", type=float, default=1e-4)
    ap.add_argument("--skein-integrator", default="rk4", choices=["rk4", "vi"])
    ap.add_argument("--mujoco-h", type=float, default=1e-5)
    ap.add_argument("--tol", type=float, default=1e-8, help="m, largest allowed position difference")
    a = ap.parse_args()
    every = 0.01
    s = skein_run(a.skein, a.case, a.skein_integrator, a.skein_h, a.duration, every)
    m = mujoco_run(a.case, a.mujoco_h, a.duration, every)
    n = min(len(s), len(m))
    assert np.allclose(s[:n, 0], m[:n, 0], atol=1e-9), "sample times differ"
    diff = np.linalg.norm(s[:n, 1:4] - m[:n, 1:4], axis=1)
    worst = float(diff.max())
    e = s[:n, 4]
    print(f"case {a.case}: Skein {a.skein_integrator.upper()} h = {a.skein_h:g} s vs MuJoCo RK4 "
          f"h = {a.mujoco_h:g} s over {a.duration:g} s: free-end position difference "
          f"max {worst:.3e} m (at t = {s[int(diff.argmax()), 0]:.2f} s); Skein energy drift "
          f"{abs(e[-1] - e[0]):.3e} J")
    if not worst <= a.tol:
        print(f"FAIL: {worst:.3e} m > {a.tol:.1e} m", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
