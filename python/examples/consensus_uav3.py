"""Fly uav3 of a distributed run with a consensus law written in Python (eq. 4.6 and 4.9).

    skein run scenarios/demo/hover8.toml --external uav3 --out runs/py-hover8 &
    python python/examples/consensus_uav3.py runs/py-hover8
"""
import sys

import numpy as np

import skein

agent = skein.Agent(sys.argv[1], sys.argv[2] if len(sys.argv) > 2 else "uav3")
k_x, k_v, a_max = agent.info["k_x"], agent.info["k_v"], agent.info["a_max"]
slot = {a: j for j, a in enumerate(agent.info["agents"])}
last = {}


def update(state, shares, leader):
    p, x, v, me = state["phase"], state["pos"], state["vel"], agent.index
    offs = agent.offsets(p)
    heard = {s["agent"]: s for s in shares}
    e_x, e_v = np.zeros(3), np.zeros(3)
    for j, a in agent.neighbours(p):  # eq. 4.6: neighbours not heard this tick drop out
        if j in heard:
            e_x += a * (heard[j]["pos"] - x - (offs[slot[j]] - offs[me]))
            e_v += a * (heard[j]["vel"] - v)
    if leader is not None:
        last["leader"] = leader
    g, l0 = agent.pin(p), last.get("leader")
    if g > 0 and l0 is not None:  # dead-reckoned to this tick
        x0 = l0["pos"] + l0["vel"] * (state["t"] - l0["t"])
        e_x += g * (x0 - x + offs[me])
        e_v += g * (l0["vel"] - v)
    acc = k_x * e_x + k_v * e_v  # eq. 4.9, saturated at a_max
    n = np.linalg.norm(acc)
    return acc * (a_max / n) if n > a_max else acc


print(agent.run(update))
