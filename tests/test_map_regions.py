"""Tests of ``ros:`` map names: parsing, list splitting, crops, poses, errors (envs.maps.region)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from benchmarks import robustness
from envs.errors import MapError
from envs.maps import Pose2D
from envs.maps.region import (
    ROS_FORMS,
    Crop,
    RosRegion,
    crop_cells,
    load_ros_region,
    map_stem,
    parse_ros_region,
    split_maps,
)
from envs.maps.resolve import resolve_map
from envs.maps.ros import read_ros_map, save_ros_map

TB3 = Path(__file__).parent / "data" / "tb3_sandbox.yaml"


def _room_map(tmp_path: Path, yaw: float = 0.0) -> Path:
    """A 6 x 4 m room (0.05 m cells, origin (10, 20)) with a 0.5 m pillar at map (3, 2)."""
    occ = np.zeros((80, 120), dtype=np.int8)
    occ[[0, -1], :] = occ[:, [0, -1]] = 100
    occ[35:45, 55:65] = 100
    return save_ros_map(tmp_path / "room.yaml", occ, 0.05, (10.0, 20.0, yaw)).yaml


def test_parse_the_three_forms():
    assert parse_ros_region("ros:a/b.yaml") == RosRegion(Path("a/b.yaml"))
    assert parse_ros_region("ros:a/b.yaml@1,2.5,3e0,4").crop == Crop(1.0, 2.5, 3.0, 4.0)
    full = parse_ros_region("ros:b.yaml@0,0,5,5@goal=4,4,1.5@start=1,1,0")
    assert full.start == Pose2D(1.0, 1.0, 0.0) and full.goal == Pose2D(4.0, 4.0, 1.5)
    assert parse_ros_region(full.text()) == full


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("paper_1", "starts with 'ros:'"),
        ("ros:", "no map_server YAML path"),
        ("ros:a.yaml@1,2,3", "4 comma-separated"),
        ("ros:a.yaml@1,2,3,x", "4 comma-separated"),
        ("ros:a.yaml@1,2,nan,4", "4 comma-separated"),
        ("ros:a.yaml@3,0,1,4", "x0 < x1"),
        ("ros:a.yaml@start=1,2", "3 comma-separated"),
        ("ros:a.yaml@end=1,2,3", "unknown field 'end'"),
        ("ros:a.yaml@0,0,1,1@0,0,2,2", "crop given twice"),
    ],
)
def test_malformed_names_name_the_problem_and_the_valid_forms(text, match):
    with pytest.raises(MapError, match=match) as info:
        parse_ros_region(text)
    message = str(info.value)
    assert message.startswith(f"map {text!r}: ") and message.count(ROS_FORMS) == 1


def test_split_keeps_the_commas_of_crops_and_poses():
    text = "paper_1,ros:d.yaml@1,2,5,6@start=2,4,-0.5,generated:3, ros:e.yaml ,ros:f.yaml@1,2,3,4,7"
    assert split_maps(text) == [
        "paper_1",
        "ros:d.yaml@1,2,5,6@start=2,4,-0.5",
        "generated:3",
        "ros:e.yaml",
        "ros:f.yaml@1,2,3,4",
        "7",  # a crop takes 4 numbers: the fifth is a map of its own (and fails to load)
    ]
    assert split_maps("ros:d.yaml@1,,2,3") == ["ros:d.yaml@1,,2,3"]  # kept whole, so parsing fails


def test_map_stem_is_a_file_name():
    assert map_stem("ros:/x/depot.yaml@15.5,3,20,6.5@start=1,2,0") == "depot_15.5_3_20_6.5"
    assert map_stem("ros:/x/depot.yaml") == "depot"
    assert map_stem("paper_1") == "paper_1"


def test_a_crop_keeps_the_cells_inside_and_moves_the_origin(tmp_path):
    cells = read_ros_map(_room_map(tmp_path))
    crop = crop_cells(cells, Crop(11.0, 20.5, 14.0, 23.5))
    assert crop.occupied.shape == (60, 60)  # centres 20.525 .. 23.475 and 11.025 .. 13.975
    assert crop.origin == pytest.approx((11.0, 20.5, 0.0))
    np.testing.assert_array_equal(crop.occupied, cells.occupied[10:70, 20:80])


def test_a_rotated_crop_blocks_what_lies_outside_it(tmp_path):
    cells = read_ros_map(_room_map(tmp_path, yaw=math.pi / 6))
    crop = Crop(9.0, 20.5, 13.0, 24.0)
    out = crop_cells(cells, crop)
    ny, nx = out.occupied.shape
    ox, oy, yaw = out.origin
    u, v = np.meshgrid((np.arange(nx) + 0.5) * 0.05, (np.arange(ny) + 0.5) * 0.05)
    x = ox + math.cos(yaw) * u - math.sin(yaw) * v
    y = oy + math.sin(yaw) * u + math.cos(yaw) * v
    outside = ~crop.contains(x, y)
    assert outside.any() and out.occupied[outside].all()
    assert not out.occupied[~outside].all()


def test_a_region_loads_with_poses_picked_inside_the_crop(tmp_path):
    path = _room_map(tmp_path)
    spec = resolve_map(f"ros:{path}@10.2,20.2,15.8,23.8")
    assert spec.room == pytest.approx((10.2, 20.2, 15.8, 23.8))
    for pose in (spec.start, spec.goal):
        assert 10.2 < pose.x < 15.8 and 20.2 < pose.y < 23.8
    assert math.hypot(spec.goal.x - spec.start.x, spec.goal.y - spec.start.y) > 1.0
    assert all(10.2 - 1e-9 <= o.bounds()[0] and o.bounds()[2] <= 15.8 + 1e-9 for o in spec.obstacles)


def test_given_poses_are_kept(tmp_path):
    path = _room_map(tmp_path)
    spec = load_ros_region(f"ros:{path}@10.2,20.2,15.8,23.8@start=11.2,21,0@goal=14.8,23,0.5")
    assert spec.start == Pose2D(11.2, 21.0, 0.0) and spec.goal == Pose2D(14.8, 23.0, 0.5)


def test_a_crop_of_the_real_tb3_map_loads():
    spec = resolve_map(f"ros:{TB3}@-3,-3,3,3")
    assert spec.room == pytest.approx((-3.0, -3.0, 3.0, 3.0))
    assert len(spec.obstacles) > 10
    assert spec.name == f"ros:{TB3}@-3,-3,3,3"


@pytest.mark.parametrize(
    ("suffix", "match"),
    [
        ("@5,5,30,30", "must lie within the map's extent x 10..16, y 20..24"),
        ("@10.2,20.2,11.2,21", "no start and goal for the pair in this region"),
        ("@10.2,20.2,15.8,23.8@start=17,21,0", "the given start .* lies outside the crop"),
        ("@10.2,20.2,15.8,23.8@start=13,22,0@goal=11.2,21,0", "overlaps"),
    ],
)
def test_bad_regions_say_why(tmp_path, suffix, match):
    with pytest.raises(MapError, match=match):
        resolve_map(f"ros:{_room_map(tmp_path)}{suffix}")


def test_a_missing_file_is_named(tmp_path):
    with pytest.raises(MapError, match="nope.yaml' does not exist.*valid forms"):
        resolve_map(f"ros:{tmp_path}/nope.yaml@0,0,1,1")


def test_robustness_and_evaluate_take_ros_regions(tmp_path, capsys):
    name = f"ros:{_room_map(tmp_path)}@10.2,20.2,15.8,23.8"
    assert robustness.parse_maps(f"paper_1,{name},generated:5") == ["paper_1", name, "generated:5"]
    from evaluation import evaluate

    with pytest.raises(SystemExit):
        evaluate.main(["--maps", f"ros:{tmp_path}/nope.yaml", "--out", str(tmp_path / "out")])
    assert "does not exist" in capsys.readouterr().err
