import gymnasium as gym
import numpy as np

import agrl.envs  # noqa: F401 - registers agrl/DiffDrive-v0


def test_gymnasium_make_reset_step_render():
    env = gym.make("agrl/DiffDrive-v0", map="dots", max_steps=5, render_mode="rgb_array")
    observation, info = env.reset(seed=0)
    assert observation.shape == (4,) and env.observation_space.contains(observation)
    assert np.allclose(info["achieved_goal"], [500.0, 500.0])
    for step in range(5):
        observation, reward, terminated, truncated, info = env.step(np.array([1.0, 1.0]))
        assert reward == 0.0 and not terminated
        assert truncated == (step == 4)
    assert np.allclose(info["achieved_goal"], [525.0, 500.0])
    assert env.render().shape == (600, 600, 3)
    _, info = env.reset(options={"state": [300.0, 300.0, 0.0]})
    assert np.allclose(info["state"], [300.0, 300.0, 0.0])


def test_gymnasium_env_in_dv_mode_turns_on_the_spot():
    env = gym.make("agrl/DiffDrive-v0", map="dots", action="dv", max_steps=5)
    env.reset(seed=0)
    assert env.action_space.shape == (2,)
    _, _, _, _, info = env.step(np.array([1.0, 0.0]))  # full turn, no speed
    assert np.allclose(info["state"][:2], [500.0, 500.0])
    assert np.isclose(info["state"][2], -np.pi / 4, atol=1e-5)
