import pytest
import torch

from agrl.modules import DistanceCellRule, GridCellRule, make_cell_rule


def test_distance_rule_keeps_states_at_least_threshold_apart():
    rule = DistanceCellRule(threshold=5.0)
    archive = torch.tensor([[0.0, 0.0]])
    candidates = torch.tensor([[3.0, 0.0], [6.0, 0.0], [8.0, 0.0], [12.0, 0.0], [0.0, 4.99]])
    matched, new = rule.assign(archive, candidates)
    assert matched[0].item() == 0 and matched[4].item() == 0  # within 5 of the archived state
    # 6 opens a cell; 8 is within 5 of it; 12 is 6 away from 6: greedy in visit order
    assert new.tolist() == [1, 3]


def test_distance_rule_matches_brute_force_greedy():
    generator = torch.Generator().manual_seed(0)
    archive = torch.rand(50, 2, generator=generator) * 100
    candidates = torch.rand(2000, 2, generator=generator) * 100
    _, new = DistanceCellRule(5.0).assign(archive, candidates)
    opened = candidates[new]
    assert torch.cdist(opened, archive).min() >= 5.0
    assert (torch.cdist(opened, opened) + torch.eye(len(opened)) * 1e9).min() >= 5.0
    kept = torch.cat((archive, opened))
    # maximality: every rejected candidate is within 5 of something kept
    rejected = torch.ones(len(candidates), dtype=torch.bool)
    rejected[new] = False
    assert (torch.cdist(candidates[rejected], kept).min(dim=1).values < 5.0).all()


def test_grid_rule_one_cell_per_box():
    rule = GridCellRule([1.0, 10.0])
    archive = torch.tensor([[0.5, 5.0]])
    candidates = torch.tensor([[0.9, 9.0], [1.2, 1.0], [1.8, 2.0], [-0.5, 0.0]])
    matched, new = rule.assign(archive, candidates)
    assert matched.tolist() == [0, -1, -1, -1]
    assert new.tolist() == [1, 3]


def test_rules_round_trip_through_their_spec_and_reject_bad_values():
    for rule in (DistanceCellRule(5.0), GridCellRule([2.0, 3.0])):
        assert make_cell_rule(rule.spec()).spec() == rule.spec()
    with pytest.raises(ValueError, match="positive"):
        DistanceCellRule(0.0)
    with pytest.raises(ValueError, match="positive"):
        GridCellRule([1.0, -1.0])
    with pytest.raises(ValueError, match="unknown cell rule"):
        make_cell_rule({"kind": "voronoi"})
