"""The README's random-policy loop: 8 F450s of hover8, each observing only its graph edges."""
import numpy as np

from skein.env import parallel_env

env = parallel_env("scenarios/demo/hover8.toml", action="acceleration", duration=20.0)
obs, infos = env.reset(seed=1)
total = {a: 0.0 for a in env.agents}
while env.agents:
    actions = {a: env.action_space(a).sample() * 0.1 for a in env.agents}
    obs, rewards, terminations, truncations, infos = env.step(actions)
    for a, r in rewards.items():
        total[a] += r
ended = {a: i["end"] for a, i in infos.items() if i["end"]}
print(f"t = {env.world.t:.2f} s; return per agent: "
      + ", ".join(f"{a} {r:.0f}" for a, r in total.items()) + f"; ended: {ended or 'none'}")
print("global state:", env.state().shape, "obs of uav1:", obs.get("uav1", np.zeros(0)).shape)
