"""Tests of the ROS map reader and writer (nav2 map_io / map_saver semantics) and of the pose picker."""

from __future__ import annotations

import math
import shutil
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from envs.errors import MapError
from envs.maps import Pose2D, load_ros_map, pair_path_exists, read_pgm
from envs.maps.feasibility import pick_pair_poses
from envs.maps.ros import read_ros_map, save_ros_map

DATA = Path(__file__).parent / "data"
TB3 = DATA / "tb3_sandbox.yaml"

# With max = 255 these thresholds are met exactly: p = 153 / 255 = 0.6 at v = 102 and p = 51 / 255 = 0.2
# at v = 204 (trinary and scale differ at p = occupied_thresh, both call p = free_thresh not free).
OCC_T, FREE_T = 0.6, 0.2


def _grey_10x10() -> np.ndarray:
    """A 10 x 10 grey ramp 0..255 whose first pixels sit on and around the thresholds."""
    grey = (np.arange(100) * 255 // 99).reshape(10, 10)
    grey.flat[:12] = [0, 19, 20, 60, 61, 100, 101, 102, 103, 204, 205, 255]
    return grey.astype(np.uint8)


def _alpha_10x10() -> np.ndarray:
    alpha = np.full((10, 10), 255, dtype=np.uint8)
    alpha[0, 5] = 254
    alpha[3, 3] = 0
    alpha[9, 9] = 128
    return alpha


def _expected(v: float, alpha: int | None, mode: str, negate: int) -> str:
    """A pixel's class by the map_server rules, one pixel at a time."""
    if mode == "raw":
        if v > 100:
            return "unknown"
        p = v / 100
        return "occupied" if p > OCC_T else "free" if p < FREE_T else "unknown"
    if alpha is not None and alpha < 255:
        return "unknown"
    p = v / 255 if negate else (255 - v) / 255
    if (p >= OCC_T) if mode == "scale" else (p > OCC_T):
        return "occupied"
    return "free" if p < FREE_T else "unknown"


def _write_image(folder: Path, kind: str, grey: np.ndarray, alpha: np.ndarray) -> str:
    if kind == "pgm":
        h, w = grey.shape
        (folder / "m.pgm").write_bytes(f"P5\n# test\n{w} {h}\n255\n".encode() + grey.tobytes())
        return "m.pgm"
    if kind == "png_alpha":
        bgra = np.dstack([grey, grey, grey, alpha])
        cv2.imwrite(str(folder / "m.png"), bgra)
        return "m.png"
    cv2.imwrite(str(folder / f"m.{kind}"), grey)
    return f"m.{kind}"


def _write_yaml(folder: Path, image: str, **keys) -> Path:
    meta = {"image": image, "resolution": 0.1, "origin": [1.0, 2.0, 0.0], **keys}
    (folder / "m.yaml").write_text(yaml.safe_dump(meta))
    return folder / "m.yaml"


# --- reading: nav2 map_io's pixel rules ---------------------------------------------------------


@pytest.mark.parametrize("kind", ["pgm", "png", "bmp", "png_alpha"])
@pytest.mark.parametrize("mode", ["trinary", "scale", "raw"])
@pytest.mark.parametrize("negate", [0, 1])
def test_pixel_rules_on_a_10x10_image(tmp_path, kind, mode, negate):
    grey, alpha = _grey_10x10(), _alpha_10x10()
    image = _write_image(tmp_path, kind, grey, alpha)
    path = _write_yaml(tmp_path, image, mode=mode, negate=negate, occupied_thresh=OCC_T, free_thresh=FREE_T)
    cells = read_ros_map(path)
    has_alpha = kind == "png_alpha"
    expected = np.array(
        [
            [
                _expected(int(grey[r, c]), int(alpha[r, c]) if has_alpha else None, mode, negate)
                for c in range(10)
            ]
            for r in range(10)
        ]
    )
    # image row 0 is the top of the map: the cells' last row
    assert np.array_equal(cells.occupied[::-1], expected == "occupied")
    assert np.array_equal(cells.unknown[::-1], expected == "unknown")
    assert np.array_equal(cells.free[::-1], expected == "free")
    assert cells.resolution == 0.1 and cells.origin == (1.0, 2.0, 0.0)
    assert len(set(expected.ravel())) == 3  # the image exercises all three classes
    if mode == "trinary" and not negate:
        assert expected[0, 7] == "unknown" and expected[0, 9] == "unknown"  # p = 0.6, p = 0.2
    if mode == "scale" and not negate:
        assert expected[0, 7] == "occupied"


def test_colour_channels_are_averaged(tmp_path):
    bgr = np.full((2, 3, 3), 254, dtype=np.uint8)
    bgr[0, 0] = (0, 30, 60)  # mean 30: p = 0.88, occupied
    bgr[1, 2] = (255, 255, 0)  # mean 170: p = 0.33, unknown
    cv2.imwrite(str(tmp_path / "c.png"), bgr)
    cells = read_ros_map(_write_yaml(tmp_path, "c.png"))
    assert np.argwhere(cells.occupied[::-1]).tolist() == [[0, 0]]
    assert np.argwhere(cells.unknown[::-1]).tolist() == [[1, 2]]


def test_unknown_keys_are_warned_about_and_ignored(tmp_path):
    # nav2's own nav2_system_tests/maps/warehouse.yaml carries "map_type: occupancy"
    shutil.copy(DATA / "tb3_sandbox.pgm", tmp_path)
    meta = {**yaml.safe_load(TB3.read_text()), "map_type": "occupancy"}
    (tmp_path / "nav2.yaml").write_text(yaml.safe_dump(meta))
    with pytest.warns(
        UserWarning, match=r"unknown key 'map_type'; the keys used are image, resolution, origin"
    ):
        cells = read_ros_map(tmp_path / "nav2.yaml")
    reference = read_ros_map(TB3)
    assert np.array_equal(cells.occupied, reference.occupied)
    assert np.array_equal(cells.unknown, reference.unknown)


# --- writing: nav2 map_saver, and round trips ---------------------------------------------------


@pytest.mark.parametrize("image_format", ["pgm", "png", "bmp"])
def test_save_then_load_round_trip(tmp_path, image_format):
    grey, alpha = _grey_10x10(), _alpha_10x10()
    source = read_ros_map(
        _write_yaml(tmp_path, _write_image(tmp_path, "png_alpha", grey, alpha), occupied_thresh=OCC_T)
    )
    files = save_ros_map(
        tmp_path / "saved.yaml", source.occupancy(), 0.1, (1.5, -2.25, 0.3), image_format=image_format
    )
    assert files.image == tmp_path / f"saved.{image_format}"
    again = read_ros_map(files.yaml)
    assert np.array_equal(again.occupied, source.occupied)
    assert np.array_equal(again.unknown, source.unknown)
    assert again.resolution == 0.1 and again.origin == (1.5, -2.25, 0.3)
    # map_saver's trinary grey levels, row 0 at the top
    pixels = cv2.imread(str(files.image), cv2.IMREAD_GRAYSCALE)
    want = np.where(source.unknown, 205, np.where(source.occupied, 0, 254))[::-1]
    assert np.array_equal(pixels, want)
    keys = [line.split(":")[0] for line in files.yaml.read_text().splitlines()]
    assert keys == ["image", "mode", "resolution", "origin", "negate", "occupied_thresh", "free_thresh"]
    meta = yaml.safe_load(files.yaml.read_text())
    assert meta["mode"] == "trinary" and meta["negate"] == 0 and meta["occupied_thresh"] == 0.65


def test_saver_thresholds_and_value_ranges(tmp_path):
    values = np.array([[-1, 0, 19, 20, 21, 64, 65, 100, 101, 127]], dtype=np.int16)
    files = save_ros_map(tmp_path / "v.yaml", values, 0.05, (0.0, 0.0))
    image, _ = read_pgm(files.image)
    # free: v <= round(100 * 0.196) = 20; occupied: v >= round(100 * 0.65) = 65; else unknown
    assert image[0].tolist() == [205, 254, 254, 254, 205, 205, 0, 0, 205, 205]
    cells = read_ros_map(files.yaml)
    assert cells.occupied[0].tolist() == [v in (65, 100) for v in values[0]]
    assert cells.unknown[0].tolist() == [v in (-1, 21, 64, 101, 127) for v in values[0]]
    assert cells.origin == (0.0, 0.0, 0.0)
    # booleans: True occupied, False free
    cells = read_ros_map(save_ros_map(tmp_path / "b.yaml", np.eye(3, dtype=bool), 0.05, (0.0, 0.0)).yaml)
    assert np.array_equal(cells.occupied, np.eye(3, dtype=bool)) and not cells.unknown.any()


def test_saver_with_nav2_free_thresh_loses_unknown_cells(tmp_path):
    # nav2's map_saver writes free_thresh 0.25: its unknown grey 205 (p = 0.196) then reads as free
    values = np.array([[-1, 0, 100]], dtype=np.int8)
    cells = read_ros_map(save_ros_map(tmp_path / "n.yaml", values, 0.05, (0, 0), free_thresh=0.25).yaml)
    assert not cells.unknown.any() and cells.free[0].tolist() == [True, True, False]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"occupancy": np.zeros((2, 2))}, "integers"),
        ({"occupancy": np.zeros(3, dtype=int)}, "2D"),
        ({"resolution": 0.0}, "resolution > 0"),
        ({"origin": (0.0, float("nan"))}, r"origin\[1\] must be a finite number"),
        ({"origin": (0.0,)}, "origin"),
        ({"free_thresh": 0.7}, "free_thresh < occupied_thresh"),
        ({"image_format": "jpg"}, "image_format must be one of pgm, png, bmp"),
    ],
)
def test_saver_rejects_bad_arguments(tmp_path, kwargs, match):
    args = {"occupancy": np.zeros((2, 2), dtype=int), "resolution": 0.05, "origin": (0.0, 0.0), **kwargs}
    with pytest.raises(MapError, match=match):
        save_ros_map(
            tmp_path / "x.yaml", args.pop("occupancy"), args.pop("resolution"), args.pop("origin"), **args
        )


def test_tb3_round_trip_gives_the_same_spec(tmp_path):
    cells = read_ros_map(TB3)
    files = save_ros_map(tmp_path / "tb3_sandbox.yaml", cells.occupancy(), cells.resolution, cells.origin)
    assert load_ros_map(files.yaml) == load_ros_map(TB3)


# --- rotated maps ---------------------------------------------------------------------------------


def _room_grid() -> np.ndarray:
    """120 x 90 cells (6 x 4.5 m at 0.05 m): walls 3 cells thick, a box, a pillar, unknown corner."""
    grid = np.zeros((90, 120), dtype=np.int8)
    grid[:3], grid[-3:], grid[:, :3], grid[:, -3:] = 100, 100, 100, 100
    grid[30:50, 70:85] = 100
    grid[60:64, 20:24] = 100
    grid[80:87, 100:117] = -1
    return grid


def _rotate(pose_xy, origin):
    (u, v), (ox, oy, yaw) = pose_xy, origin
    return ox + math.cos(yaw) * u - math.sin(yaw) * v, oy + math.sin(yaw) * u + math.cos(yaw) * v


@pytest.mark.parametrize("yaw", [0.5, -2.0, math.pi / 2])
def test_rotated_map_rotates_boxes_and_poses(tmp_path, yaw):
    grid, res, origin = _room_grid(), 0.05, (1.0, -2.0, yaw)
    flat = load_ros_map(save_ros_map(tmp_path / "flat.yaml", grid, res, (0.0, 0.0)).yaml)
    spec = load_ros_map(save_ros_map(tmp_path / "rot.yaml", grid, res, origin).yaml)
    corners = np.array([_rotate(p, origin) for p in [(0, 0), (6, 0), (6, 4.5), (0, 4.5)]])
    assert spec.room == pytest.approx((*corners.min(axis=0), *corners.max(axis=0)), abs=1e-12)
    # the image's boxes: the flat map's, moved by the origin pose
    turned = [b for b in spec.obstacles if b.yaw == yaw]
    assert len(turned) == len(flat.obstacles)
    for box, ref in zip(turned, flat.obstacles, strict=True):
        assert (box.x, box.y) == pytest.approx(_rotate((ref.x, ref.y), origin), abs=1e-9)
        assert (box.size_x, box.size_y) == (ref.size_x, ref.size_y)
    # the poses: the flat map's, moved; heading along the map's x axis
    for pose, ref in ((spec.start, flat.start), (spec.goal, flat.goal)):
        assert (pose.x, pose.y) == pytest.approx(_rotate((ref.x, ref.y), origin), abs=1e-9)
        assert pose.theta == pytest.approx(yaw)
    assert spec.footprint_collisions(spec.start) == [] and spec.footprint_collisions(spec.goal) == []
    # world occupancy: blocked inside the image where the map is, walled outside it
    world = spec.occupancy_grid(resolution=0.03, walls=False)  # no cell centre on a box edge
    gx, gy = world.cell_to_world(*np.indices(world.shape))
    c, s = math.cos(yaw), math.sin(yaw)
    u, v = c * (gx - 1.0) + s * (gy + 2.0), c * (gy + 2.0) - s * (gx - 1.0)
    margin = 2 * res
    in_room = (gx < spec.room[2]) & (gy < spec.room[3])  # the grid's last cells may pass the room
    outside = ((u < -1e-9) | (u > 6 + 1e-9) | (v < -1e-9) | (v > 4.5 + 1e-9)) & in_room
    assert world.occupied[outside].all()
    inner = (u > margin) & (u < 6 - margin) & (v > margin) & (v < 4.5 - margin)
    cell_blocked = (grid != 0)[np.floor(v[inner] / res).astype(int), np.floor(u[inner] / res).astype(int)]
    agreement = np.mean(world.occupied[inner] == cell_blocked)
    assert agreement > 0.99
    axis_aligned = [b for b in spec.obstacles if b.yaw == 0.0]
    if yaw == math.pi / 2:
        assert spec.room == pytest.approx((1.0 - 4.5, -2.0, 1.0, 4.0), abs=1e-9)
        assert axis_aligned == []  # a quarter turn leaves nothing outside the image
    else:
        assert axis_aligned


def test_rotated_map_is_feasible_for_the_pair_search(tmp_path):
    spec = load_ros_map(save_ros_map(tmp_path / "rot.yaml", _room_grid(), 0.05, (0.0, 0.0, 0.7)).yaml)
    assert pair_path_exists(spec)


# --- start and goal: vectorised choice ----------------------------------------------------------


def _two_rooms(door: bool) -> np.ndarray:
    """80 x 200 cells (4 x 10 m at 0.05 m): a 7 m room and a 3 m room, a wall at x = 7 m."""
    grid = np.zeros((80, 200), dtype=np.int8)
    grid[:2], grid[-2:], grid[:, :2], grid[:, -2:] = 100, 100, 100, 100
    grid[:, 140:142] = 100
    if door:
        grid[25:55, 140:142] = 0
    return grid


@pytest.mark.parametrize("door", [False, True])
def test_goal_is_reachable_from_the_start(tmp_path, door):
    path = save_ros_map(tmp_path / "two.yaml", _two_rooms(door), 0.05, (0.0, 0.0)).yaml
    spec = load_ros_map(path, goal_distance=5.5)
    assert spec.start.x < 7.0  # the bigger room has the farthest-from-collision pose
    distance = math.hypot(spec.goal.x - spec.start.x, spec.goal.y - spec.start.y)
    if door:
        assert spec.goal.x > 7.1 and distance == pytest.approx(5.5, abs=0.05)
        assert pair_path_exists(spec)
    else:  # the 3 m room holds poses at 5.5 m, but the pair cannot get there
        assert spec.goal.x < 7.0 and distance < 5.0


def test_reaching_the_goal_may_need_rotations(tmp_path):
    # room A (bottom) and room B (top) joined by a 0.8 m wide vertical corridor: the pair, 1.18 m
    # long, goes up it only turned by 90 degrees
    grid = np.full((160, 100), 100, dtype=np.int8)
    grid[2:60, 2:98] = 0
    grid[100:158, 2:98] = 0
    grid[60:100, 42:58] = 0
    spec = load_ros_map(save_ros_map(tmp_path / "ab.yaml", grid, 0.05, (0.0, 0.0)).yaml, goal_distance=5.0)
    low, high = sorted((spec.start.y, spec.goal.y))
    assert low < 3.0 and high > 5.0
    assert spec.start.theta == 0.0 and spec.goal.theta == 0.0


def test_given_pose_is_kept_and_the_other_chosen(tmp_path):
    path = save_ros_map(tmp_path / "two.yaml", _two_rooms(True), 0.05, (0.0, 0.0)).yaml
    start = Pose2D(2.0, 2.0, math.pi / 2)
    spec = load_ros_map(path, start=start)
    assert spec.start == start and spec.goal.theta == 0.0
    assert math.hypot(spec.goal.x - 2.0, spec.goal.y - 2.0) == pytest.approx(2.3, abs=0.05)
    goal = Pose2D(8.5, 2.0, 0.0)
    spec = load_ros_map(path, goal=goal)
    assert spec.goal == goal and spec.footprint_collisions(spec.start) == []
    with pytest.raises(MapError, match="given start/goal pose cannot be used"):
        load_ros_map(path, start=Pose2D(7.0, 0.6, 0.0))  # across the wall, beside the door


def test_picker_errors_and_fine_maps():
    blocked = np.zeros((10, 10), dtype=bool)
    with pytest.raises(MapError, match="no pose of the map fits"):
        pick_pair_poses(blocked, ~blocked, 0.05)
    with pytest.raises(MapError, match="one shape"):
        pick_pair_poses(blocked, blocked[:5], 0.05)
    with pytest.raises(MapError, match="headings must be an integer >= 4"):
        pick_pair_poses(blocked, ~blocked, 0.05, headings=2)
    # a 0.02 m map is searched on 0.06 m lattice cells (3 x 3 map cells each)
    blocked = np.ones((150, 250), dtype=bool)
    blocked[5:-5, 5:-5] = False
    blocked[60:90, 100:110] = True
    picked = pick_pair_poses(blocked, ~blocked, 0.02, goal_distance=2.0)
    assert picked.lattice_resolution == pytest.approx(0.06)
    assert math.hypot(picked.goal.x - picked.start.x, picked.goal.y - picked.start.y) == pytest.approx(
        2.0, abs=0.05
    )


@pytest.mark.slow
def test_a_1000_by_1700_map_loads_in_under_5_s(tmp_path):
    from benchmarks.map_load import synthetic_warehouse

    path = save_ros_map(tmp_path / "warehouse.yaml", synthetic_warehouse(), 0.03, (0.0, 0.0)).yaml
    begin = time.perf_counter()
    spec = load_ros_map(path)
    assert time.perf_counter() - begin < 5.0
    assert math.hypot(spec.goal.x - spec.start.x, spec.goal.y - spec.start.y) == pytest.approx(2.3, abs=0.05)
