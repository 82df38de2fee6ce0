import pytest
import torch
from tensordict import TensorDict
from torchrl.objectives.value import TD0Estimator

from agrl.modules import NStepTransitions, window_return
from agrl.modules.learn.n_step import STEPS_KEY


def _episodes():
    """Two robots x 6 steps; robot 0 runs two episodes of 3 steps, robot 1 one of 6."""
    done = torch.zeros(2, 6, 1, dtype=torch.bool)
    done[0, 2] = done[0, 5] = done[1, 5] = True
    position = torch.arange(12.0).view(2, 6, 1)
    return TensorDict(
        {
            "observation": position - 1,
            "next": {
                "observation": position,
                "achieved_goal": position,
                "reward": torch.arange(1.0, 13.0).view(2, 6, 1),
                "done": done,
                "truncated": done.clone(),
                "terminated": torch.zeros_like(done),
            },
        },
        batch_size=[2, 6],
    )


def test_windows_stop_at_the_end_of_their_episode():
    episodes = _episodes()
    out = NStepTransitions(3, gamma=0.5)(episodes)
    assert out[STEPS_KEY].squeeze(-1).tolist() == [[3, 2, 1, 3, 2, 1], [3, 3, 3, 3, 2, 1]]
    assert out["next", "observation"].squeeze(-1).tolist() == [
        [2, 2, 2, 5, 5, 5],
        [8, 9, 10, 11, 11, 11],
    ]
    window = out["next", "achieved_goal_window"].squeeze(-1)
    assert window[0, 1].tolist() == [1, 2, 2]  # padded with the episode's last
    assert window[1, 0].tolist() == [6, 7, 8]
    # the n-step reward: 1 + 0.5 * 2 + 0.25 * 3, and a window cut by the episode's end
    assert out["next", "reward"][0, 0].item() == pytest.approx(2.75)
    assert out["next", "reward"][0, 1].item() == pytest.approx(2 + 0.5 * 3)
    # the episode boundaries stay those of each step, for relabelling
    assert torch.equal(out["next", "done"], episodes["next", "done"])
    assert torch.equal(out["next", "truncated"], episodes["next", "truncated"])
    assert torch.equal(out["observation"], episodes["observation"])


def test_one_step_transitions_are_the_collected_ones():
    episodes = _episodes()
    out = NStepTransitions(1, gamma=0.9)(episodes)
    assert (out["next"].exclude("achieved_goal_window") == episodes["next"]).all()
    assert (out[STEPS_KEY] == 1).all()


def test_window_return_counts_only_the_steps_of_each_transition():
    rewards = torch.tensor([[1.0, 1.0, 1.0], [2.0, 4.0, 8.0]]).unsqueeze(-1)
    steps = torch.tensor([[2], [3]])
    assert window_return(rewards, steps, 0.5).squeeze(-1).tolist() == [1.5, 2 + 2 + 2]


def test_torchrls_td0_target_discounts_by_the_steps_to_the_next_observation():
    td = TensorDict(
        {
            STEPS_KEY: torch.tensor([[1], [3]]),
            "next": {
                "reward": torch.ones(2, 1),
                "done": torch.zeros(2, 1, dtype=torch.bool),
                "terminated": torch.zeros(2, 1, dtype=torch.bool),
            },
        },
        batch_size=[2],
    )
    estimator = TD0Estimator(gamma=0.5, value_network=None)
    assert estimator.tensor_keys.steps_to_next_obs == STEPS_KEY
    target = estimator.value_estimate(td, next_value=torch.full((2, 1), 8.0))
    assert target.squeeze(-1).tolist() == [1 + 0.5 * 8, 1 + 0.125 * 8]


@pytest.mark.parametrize(("n", "gamma"), [(0, 0.9), (True, 0.9), (2, 1.5)])
def test_bad_settings_are_refused(n, gamma):
    with pytest.raises(ValueError, match="n must be|gamma must be"):
        NStepTransitions(n, gamma)
