import numpy as np
import pytest
from PIL import Image

from agrl.envs.maps import (
    BUILTIN_MAPS,
    WORLD_SIZE,
    OccupancyMap,
    blocked_cells,
    builtin_obstacles,
    load_obstacles,
)


@pytest.mark.parametrize("name", BUILTIN_MAPS)
def test_shipped_pbm_files_are_the_geometry(name):
    assert np.array_equal(load_obstacles(name), builtin_obstacles(name))


def test_dots_geometry_matches_the_original_measurements():
    grid = OccupancyMap.from_spec("dots", robot_radius=10.0)
    assert grid.obstacle_fraction == pytest.approx(0.42, abs=0.01)
    assert grid.is_free_xy(500, 500)
    assert not grid.is_free_xy(126, 105)  # a disc centre


def test_blocked_cells_are_conservative():
    obstacles = np.zeros((WORLD_SIZE, WORLD_SIZE), dtype=bool)
    obstacles[300, 300] = True
    blocked = blocked_cells(obstacles, radius=10.0)
    rows, cols = np.nonzero(~blocked)
    # every point of every free cell is more than 10 units from the obstacle pixel (300, 300)
    for dx, dy in [(0, 0), (1, 0), (0, 1), (1, 1)]:
        distance = np.hypot(cols + dx - 300, rows + dy - 300)
        assert distance.min() > 10.0
    assert blocked[300, 311 - 12 : 311].all()  # cells closer than 10 are blocked
    assert blocked[0].all() and blocked[:, -1].all()  # the outside counts as obstacle


def test_user_map_is_scaled_and_reachability_is_the_start_component(tmp_path):
    image = np.full((300, 300), 255, dtype=np.uint8)
    image[:, 145:155] = 0  # a wall splitting the map in two halves
    path = tmp_path / "split.png"
    Image.fromarray(image).save(path)
    grid = OccupancyMap.from_spec(path, robot_radius=10.0, start=(100, 300, 0))
    assert grid.obstacles.shape == (WORLD_SIZE, WORLD_SIZE)
    assert grid.reachable[300, 100] and not grid.reachable[300, 500]
    assert not grid.blocked[300, 500]  # free, just not reachable


@pytest.mark.parametrize(
    ("spec", "message"),
    [("no_such_map", "neither a built-in map"), ("", "neither a built-in map")],
)
def test_unknown_map_is_a_clear_error(spec, message):
    with pytest.raises(ValueError, match=message):
        load_obstacles(spec)


def test_unreadable_and_non_square_images_are_clear_errors(tmp_path):
    garbage = tmp_path / "garbage.png"
    garbage.write_bytes(b"not an image at all")
    with pytest.raises(ValueError, match="not a readable image"):
        load_obstacles(garbage)
    wide = tmp_path / "wide.png"
    Image.fromarray(np.full((100, 200), 255, dtype=np.uint8)).save(wide)
    with pytest.raises(ValueError, match="must be square"):
        load_obstacles(wide)


def test_start_inside_an_obstacle_is_a_clear_error():
    with pytest.raises(ValueError, match="start pose"):
        OccupancyMap.from_spec("dots", robot_radius=10.0, start=(126, 105, 0))
    with pytest.raises(ValueError, match="start pose"):
        OccupancyMap.from_spec("dots", robot_radius=10.0, start=(5000, 105, 0))
    with pytest.raises(ValueError, match="finite"):
        OccupancyMap.from_spec("dots", robot_radius=10.0, start=(float("nan"), 105, 0))
