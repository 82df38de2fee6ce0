"""Go-Explore's parts: the cell archive, cell rules and selectors, the collector, the
uniform-sampling baseline and coverage."""

from agrl.modules.explore.archive import CellArchive
from agrl.modules.explore.cell_rules import CellRule, DistanceCellRule, GridCellRule, make_cell_rule
from agrl.modules.explore.coverage import Coverage, measure_coverage
from agrl.modules.explore.go_explore import GoExploreCollector
from agrl.modules.explore.selectors import (
    CellSelector,
    CountBasedSelector,
    FrontierSelector,
    StartOnlySelector,
    UniformSelector,
    make_selector,
)
from agrl.modules.explore.uniform import UniformStateSampler

__all__ = [
    "CellArchive",
    "CellRule",
    "CellSelector",
    "CountBasedSelector",
    "Coverage",
    "DistanceCellRule",
    "FrontierSelector",
    "GoExploreCollector",
    "GridCellRule",
    "StartOnlySelector",
    "UniformSelector",
    "UniformStateSampler",
    "make_cell_rule",
    "make_selector",
    "measure_coverage",
]
