"""The PettingZoo and Gymnasium environments: the libraries' own API tests, seeding,
observations limited to the graph, terminations, and the vector form against the single one."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

from conftest import scenario
from skein import VecWorld, World
from skein.env import SingleAgentEnv, VectorEnv, parallel_env

HOVER8 = scenario("demo/hover8.toml")
G = 9.80665


def test_pettingzoo_parallel_api():
    env = parallel_env(HOVER8, duration=4.0)
    parallel_api_test(env, num_cycles=400)


@pytest.mark.parametrize("action", ["acceleration", "thrust_rates", "rotors"])
def test_gymnasium_check_env(action):
    check_env(SingleAgentEnv(HOVER8, "uav3", action=action, duration=2.0), skip_render_check=True)


def test_spaces_and_observation_layout():
    env = parallel_env(HOVER8)
    assert env.possible_agents == [f"uav{i}" for i in range(1, 9)]
    obs, _ = env.reset(seed=3)
    # full graph: 7 in-neighbours of 11 values, own block 17, no leader block for unpinned ones
    for a, o in obs.items():
        assert o.shape == env.observation_space(a).shape
        assert o.shape[0] in (17 + 7 * 11, 17 + 7 * 11 + 11)
        q = o[6:10]
        assert abs(np.linalg.norm(q) - 1.0) < 1e-6
    assert env.action_space("uav1").shape == (3,)
    assert env.state().shape == (13 * 8 + 10,)


def rollout(env, seed, steps, scale=0.3):
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=seed)
    trace = [np.concatenate([obs[a] for a in sorted(obs)])]
    for _ in range(steps):
        acts = {a: env.action_space(a).sample() * 0 + rng.uniform(-scale, scale, 3)
                for a in env.agents}
        obs, *_ = env.step(acts)
        trace.append(np.concatenate([obs[a] for a in sorted(obs)]))
    return np.array(trace), env.state()


def test_reset_seed_reproduces_bit_for_bit():
    env = parallel_env(HOVER8, duration=10.0)
    a, sa = rollout(env, 7, 300)
    b, sb = rollout(env, 7, 300)
    assert np.array_equal(a, b) and np.array_equal(sa, sb)
    c, _ = rollout(env, 8, 300)
    # another seed draws other sensor noise: the observations differ
    assert not np.array_equal(a, c)


def test_lossy_links_deliver_what_the_graph_delivers():
    """On s2-c3-lossy an in-neighbour's share arrives on a fraction of ticks near 1 − loss;
    on the loss-free hover8 every share arrives."""
    import tomllib

    lossy = scenario("formation/s2-c3-lossy.toml")
    with open(lossy, "rb") as f:
        loss = tomllib.load(f)["network"]["loss"]
    for path, expect in [(HOVER8, 1.0), (lossy, 1.0 - loss)]:
        env = parallel_env(path, duration=8.0)
        obs, _ = env.reset(seed=2)
        heard, slots = 0, 0
        for _ in range(500):
            obs, *_ = env.step({a: np.zeros(3) for a in env.agents})
            for o in obs.values():
                nb = o[17:17 + 11 * ((len(o) - 17) // 11)].reshape(-1, 11)
                active = nb[:, 0] > 0
                heard += int(nb[active, 1].sum())
                slots += int(active.sum())
        assert slots > 0
        assert abs(heard / slots - expect) < 0.05, (path, heard / slots, expect)


def test_terrain_strike_and_collision_end_an_episode():
    w = World(HOVER8, "acceleration", ["uav1"], 1, 30.0)
    ended = [None]
    for k in range(3000):
        # climb at 3 m/s² for 1.5 s, then command free fall (thrust at its floor)
        a = np.array([0.0, 0.0, -3.0 if k < 150 else G])
        _, _, ended, trunc = w.step([a])
        if ended[0]:
            break
    assert ended[0] == "terrain", ended
    w = World(HOVER8, "acceleration", ["uav1", "uav2"], 1, 30.0)
    for k in range(3000):
        up = k < 300
        a1 = np.array([0.0, 0.0 if up else 2.0, -2.0 if k < 100 else 0.0])
        a2 = np.array([0.0, 0.0 if up else -2.0, -2.0 if k < 100 else 0.0])
        _, _, ended, trunc = w.step([a1, a2])
        if any(ended):
            break
    assert ended == ["collision", "collision"], ended


M, K_F = 1.5, 1.5e-7  # F450: kg, N/rpm² (Table 4.6)


@pytest.mark.parametrize("action", ["acceleration", "thrust_rates", "rotors"])
def test_action_kinds_climb_then_hold(action):
    """Each abstraction climbs on more than hover thrust, then holds a near-constant height
    on hover thrust: acceleration 0 (the SE(3) stack); m g at zero rates; and every rotor at
    √(m g / 4 k_F)."""
    climb = {"acceleration": [0.0, 0.0, -1.0],
             "thrust_rates": [M * (G + 1.0), 0.0, 0.0, 0.0],
             "rotors": [np.sqrt(M * (G + 1.0) / (4 * K_F))] * 4}[action]
    hold = {"acceleration": [0.0, 0.0, 0.0],
            "thrust_rates": [M * G, 0.0, 0.0, 0.0],
            "rotors": [np.sqrt(M * G / (4 * K_F))] * 4}[action]
    w = World(HOVER8, action, ["uav1"], 1, 20.0)
    for k in range(800):
        obs, _, ended, _ = w.step([np.array(climb if k < 200 else hold)])
        assert ended[0] is None, (action, k, ended)
    o = obs[0]
    assert o[2] < -1.0, (action, "climbed", o[2])
    # drag bleeds the climb rate off at hover thrust; the attitude stays level
    assert abs(o[5]) < 0.5, (action, "vertical speed", o[5])
    assert abs(o[6]) > 0.999, (action, "tilted", o[6:10])


def test_vector_form_equals_single_worlds():
    """World e of a VecWorld seeded s is the single World seeded s + e, bit for bit, and a
    world whose agent ended starts its next episode on the following step."""
    n, steps = 3, 200
    vec = VecWorld(HOVER8, n, "acceleration", ["uav2"], 10, 30.0, 2)
    rng = np.random.default_rng(5)
    acts = rng.uniform(-1, 1, size=(steps, n, 1, 3))
    obs_v = vec.reset(10)
    for k in range(steps):
        obs_v, rew, term, trunc = vec.step(acts[k])
    for e in range(n):
        w = World(HOVER8, "acceleration", ["uav2"], 10 + e, 30.0)
        for k in range(steps):
            o, *_ = w.step([acts[k, e, 0]])
        assert np.array_equal(o[0], obs_v[e, 0]), e
    env = VectorEnv(HOVER8, "uav2", num_envs=2, duration=0.05)
    o, _ = env.reset(seed=1)
    for k in range(5):
        o, r, te, tr, _ = env.step(np.zeros((2, 3)))
        if k == 4:
            assert tr.all(), tr  # 5 ticks of 10 ms
    o, r, te, tr, _ = env.step(np.zeros((2, 3)))
    assert not tr.any() and (r == 0).all()  # the autoreset step


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="not a node"):
        World(HOVER8, "acceleration", ["uav99"])
    with pytest.raises(ValueError, match="unknown action"):
        World(HOVER8, "throttle")
    with pytest.raises(ValueError):
        World(scenario("demo/nonexistent.toml"))
    w = World(HOVER8, "acceleration", ["uav1"])
    with pytest.raises(ValueError, match="non-finite"):
        w.step([np.array([np.nan, 0.0, 0.0])])
    with pytest.raises(ValueError, match="expected 3"):
        w.step([np.zeros(4)])


def test_mixed_kinds_have_their_own_spaces():
    """airship-formation: the airship takes its 12 actuators (thrusts ±25 N, tilts, fins),
    the multi-rotors an acceleration; PettingZoo's API test passes on the mixed team."""
    env = parallel_env(scenario("demo/airship-formation.toml"), duration=2.0)
    assert env.world.kinds[0] == "airship"
    ship, uav = env.possible_agents[0], env.possible_agents[1]
    assert env.action_space(ship).shape == (12,) and env.action_space(uav).shape == (3,)
    assert env.action_space(ship).high[0] == 25.0
    assert env.observation_space(ship).shape != env.observation_space(uav).shape
    parallel_api_test(env, num_cycles=200)
