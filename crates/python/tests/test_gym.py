"""activetouch/EdgeFollow-v0: registered on import, passes check_env, is deterministic per seed,
and closes a disk for a policy that knows where the edge is."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import activetouch.gym  # noqa: F401  (registers the environment)


def make(**kw):
    return gymnasium.make("activetouch/EdgeFollow-v0", **kw)


@pytest.mark.parametrize("kw", [dict(), dict(sensor="icub-edge", object="ellipse:a=30,b=20", observe_belief=True)])
def test_check_env_passes(kw):
    env = make(**kw)
    check_env(env.unwrapped, skip_render_check=True)


def rollout(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    out = [obs.copy()]
    rewards = []
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append(obs.copy())
        rewards.append(r)
        if term or trunc:
            break
    return out, rewards


def test_same_seed_same_episode_other_seed_other_taps():
    env = make()
    actions = [np.array([0.5, 3.0], np.float32)] * 5
    a, ra = rollout(env, 7, actions)
    b, rb = rollout(env, 7, actions)
    c, _ = rollout(env, 8, actions)
    assert all(np.array_equal(x, y) for x, y in zip(a, b)) and ra == rb
    assert not np.array_equal(a[0], c[0])


def test_an_edge_servo_with_the_true_distance_closes_the_disk():
    env = make(object="disk:radius=20")
    obs, info = env.reset(seed=1)
    total = 0.0
    for _ in range(200):
        radial = float(np.clip(-info["distance_mm"], -4, 4))
        obs, reward, terminated, truncated, info = env.step(np.array([radial, 3.0], np.float32))
        total += reward
        if terminated or truncated:
            break
    assert terminated and info["closed"] and not info["lost"]
    assert total > 0.8 * info["perimeter_mm"]


def test_walking_away_from_the_edge_is_lost_with_a_negative_reward():
    env = make()
    env.reset(seed=3)
    # The first move turns the heading outward; the next ones go straight on, away from the edge.
    for k in range(20):
        move = [5.0, 0.0] if k == 0 else [0.0, 5.0]
        obs, reward, terminated, truncated, info = env.step(np.array(move, np.float32))
        if terminated:
            break
    assert terminated and info["lost"] and not info["closed"]
    assert reward < 0
