"""Tests of envs.maps: specs, rasterisation, YAML and ROS files, generator, feasibility."""

from __future__ import annotations

import dataclasses
import math
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from envs import geometry as geo
from envs.errors import MapError
from envs.maps import (
    BoxObstacle,
    CylinderObstacle,
    GeneratorOptions,
    MapSpec,
    MovingObstacle,
    Pose2D,
    generate_cluttered_map,
    load_map,
    load_map_yaml,
    load_ros_map,
    map_from_dict,
    map_to_dict,
    named_maps,
    pair_footprint,
    pair_path_exists,
    pair_path_search,
    read_pgm,
    read_ros_cells,
    save_map_yaml,
)

DATA = Path(__file__).parent / "data"
TB3 = DATA / "tb3_sandbox.yaml"
FUZZ = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _simple_map(**overrides) -> MapSpec:
    fields = dict(
        name="simple",
        room=(0.0, 0.0, 4.0, 4.0),
        obstacles=(BoxObstacle(2.0, 2.0, 0.5, 0.5, 0.4), CylinderObstacle(3.0, 0.5, 0.2, 0.5)),
        start=Pose2D(1.0, 1.0, 0.0),
        goal=Pose2D(3.0, 3.0, 0.0),
    )
    fields.update(overrides)
    return MapSpec(**fields)


# --- footprint and spec validation -------------------------------------------------------------


def test_pair_footprint_extent_matches_geometry():
    polys = pair_footprint(Pose2D(0.0, 0.0, 0.0))
    assert len(polys) == 5
    pts = np.concatenate(polys)
    half_length = geo.PELVIS_TO_TABLE_CENTRE + geo.ROBOT_FOOTPRINT_LENGTH / 2
    assert pts[:, 0].max() == pytest.approx(half_length)
    assert pts[:, 0].min() == pytest.approx(-half_length)
    assert pts[:, 1].max() == pytest.approx(geo.ROBOT_FOOTPRINT_WIDTH / 2)
    # robot 2 lies ahead along theta
    rotated = pair_footprint(Pose2D(1.0, 2.0, math.pi / 2))
    assert rotated[1].mean(axis=0) == pytest.approx([1.0, 2.0 + geo.PELVIS_TO_TABLE_CENTRE])
    assert rotated[0].mean(axis=0) == pytest.approx([1.0, 2.0 - geo.PELVIS_TO_TABLE_CENTRE])


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"obstacles": (BoxObstacle(3.9, 2.0, 0.5, 0.5, 0.4),)}, r"obstacles\[0\].*outside the room"),
        ({"room": (0.0, 0.0, -1.0, 4.0)}, r"room must satisfy x_min < x_max"),
        ({"start": Pose2D(0.3, 1.0, 0.0)}, r"start.*outside the room"),
        ({"goal": Pose2D(2.0, 2.0, 0.0)}, r"goal.*overlaps obstacles\[0\]"),
        (
            {"moving": (MovingObstacle(5, 1.0, Pose2D(1.0, 3.0)),)},
            r"moving\[0\]\.index.*valid: 0\.\.1",
        ),
        (
            {"moving": (MovingObstacle(0, 1.0, Pose2D(5.0, 3.0)),)},
            r"moving\[0\].*outside the room",
        ),
        ({"name": ""}, r"name must be a non-empty string"),
        ({"obstacles": None}, r"obstacles must be a tuple of BoxObstacle/CylinderObstacle"),
    ],
)
def test_map_spec_validation_messages(overrides, match):
    with pytest.raises(MapError, match=match):
        _simple_map(**overrides)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: BoxObstacle(1.0, 1.0, -0.5, 0.5, 0.4), r"BoxObstacle\.size_x.*positive"),
        (lambda: BoxObstacle(1.0, 1.0, 0.5, 0.5, 0.0), r"BoxObstacle\.height.*positive"),
        (lambda: CylinderObstacle(1.0, 1.0, 0.0, 0.4), r"CylinderObstacle\.radius.*positive"),
        (lambda: Pose2D(float("nan"), 0.0), r"Pose2D\.x.*finite"),
        (lambda: Pose2D("1", 0.0), r"Pose2D\.x.*number"),
        (lambda: MovingObstacle(0, -1.0, Pose2D(0.0, 0.0)), r"time_s must be >= 0"),
    ],
)
def test_primitive_validation_messages(make, match):
    with pytest.raises(MapError, match=match):
        make()


def test_obstacles_at_applies_moves_in_time():
    spec = _simple_map(moving=(MovingObstacle(0, 10.0, Pose2D(1.0, 3.2, 0.3)),))
    assert spec.obstacles_at(9.9)[0] == spec.obstacles[0]
    moved = spec.obstacles_at(10.0)[0]
    assert (moved.x, moved.y, moved.yaw) == (1.0, 3.2, 0.3)
    assert moved.size_x == spec.obstacles[0].size_x


# --- rasterisation -------------------------------------------------------------------------------


def test_rasterise_known_box_gives_expected_cells():
    spec = _simple_map(obstacles=(BoxObstacle(2.0, 2.0, 0.5, 0.5, 0.4),))
    grid = spec.occupancy_grid(resolution=0.1, walls=False)
    assert grid.shape == (40, 40)
    rows, cols = np.nonzero(grid.occupied)
    # box [1.75, 2.25]^2: cell centres 1.85 .. 2.15 are inside (cells 18..21)
    assert set(rows) == set(cols) == {18, 19, 20, 21}
    assert grid.occupied.sum() == 16
    touched = spec.occupancy_grid(resolution=0.1, conservative=True, walls=False)
    rows, cols = np.nonzero(touched.occupied)
    assert set(rows) == set(cols) == set(range(17, 23))


def test_rasterise_rotated_box_and_cylinder():
    diamond = BoxObstacle(2.0, 2.0, 0.6, 0.6, 0.4, yaw=math.pi / 4)
    cyl = CylinderObstacle(3.0, 1.0, 0.2, 0.5)
    spec = _simple_map(obstacles=(diamond, cyl))
    grid = spec.occupancy_grid(resolution=0.05, walls=False)
    xs, ys = grid.cell_to_world(*np.indices(grid.shape))
    inside_diamond = np.abs(xs - 2.0) + np.abs(ys - 2.0) < 0.3 * math.sqrt(2)
    inside_disc = np.hypot(xs - 3.0, ys - 1.0) < 0.2
    assert np.array_equal(grid.occupied, inside_diamond | inside_disc)


def test_grid_walls_and_coordinates():
    spec = _simple_map(obstacles=())
    grid = spec.occupancy_grid(resolution=0.25)
    assert grid.shape == (16, 16)
    assert grid.origin == (0.0, 0.0)
    assert grid.occupied[0].all() and grid.occupied[-1].all()
    assert grid.occupied[:, 0].all() and grid.occupied[:, -1].all()
    assert not grid.occupied[1:-1, 1:-1].any()
    row, col = grid.world_to_cell(1.3, 0.6)
    assert (row, col) == (2, 5)
    assert grid.cell_to_world(row, col) == pytest.approx((1.375, 0.625))
    assert grid.is_occupied(-1.0, 1.0)
    with pytest.raises(ValueError):
        grid.occupied[3, 3] = True


# --- YAML format ---------------------------------------------------------------------------------


def test_yaml_round_trip(tmp_path):
    spec = _simple_map(
        obstacles=(BoxObstacle(2.0, 2.0, 0.5, 0.4, 0.4, yaw=0.3), CylinderObstacle(3.0, 0.5, 0.2, 0.5)),
        moving=(MovingObstacle(1, 12.5, Pose2D(3.2, 3.6, 0.0)),),
        description="round trip",
    )
    path = tmp_path / "m.yaml"
    save_map_yaml(spec, path)
    assert load_map_yaml(path) == spec
    assert load_map(path) == spec
    generated = generate_cluttered_map(3)
    save_map_yaml(generated, path)
    assert load_map_yaml(path) == generated


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda d: d.update(colour="red"), r"unknown key 'colour'; valid keys: name, room"),
        (lambda d: d.pop("goal"), r"missing key 'goal'"),
        (lambda d: d["start"].pop("x"), r"map\.start: missing key 'x'"),
        (lambda d: d["start"].update(x="one"), r"map\.start\.x must be a number"),
        (lambda d: d.update(room=[0, 0, 4]), r"map\.room must be \[x_min"),
        (lambda d: d["obstacles"][0].update(type="cone"), r"type must be one of box, cylinder"),
        (lambda d: d["obstacles"][0].update(radius=1.0), r"unknown key 'radius'; valid keys"),
        (lambda d: d["obstacles"][1].pop("radius"), r"missing key 'radius'"),
        (lambda d: d.update(obstacles={"a": 1}), r"map\.obstacles must be a list"),
        (lambda d: d["obstacles"][0].update(size_x=True), r"size_x must be a number"),
        (lambda d: d.update(moving=[{"index": 1.5, "time_s": 0, "pose": {"x": 1, "y": 1}}]), "index"),
    ],
)
def test_malformed_map_yaml(tmp_path, mutate, match):
    data = map_to_dict(_simple_map())
    mutate(data)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(MapError, match=match):
        load_map_yaml(path)


def test_yaml_not_a_mapping_and_unsafe_tags(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("- 1\n- 2\n")
    with pytest.raises(MapError, match="must be a mapping"):
        load_map_yaml(path)
    path.write_text("name: !!python/object/apply:os.system ['true']\n")
    with pytest.raises(MapError, match="not valid YAML"):
        load_map_yaml(path)
    with pytest.raises(MapError, match="unknown map 'nope'.*paper_1"):
        load_map("nope")


_JUNK = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=5),
    st.just(float("nan")),
    st.just(float("inf")),
    st.lists(st.integers(), max_size=3),
    st.just(-1.0),
)


@FUZZ
@given(data=st.data())
def test_fuzzed_map_values_raise_map_error(data):
    doc = map_to_dict(_simple_map())
    # pick a scalar leaf to corrupt
    leaves = [("start", k) for k in ("x", "y", "theta")] + [
        ("obstacles", 0, k) for k in ("x", "size_x", "size_y", "height", "yaw")
    ]
    leaf = data.draw(st.sampled_from(leaves))
    junk = data.draw(_JUNK)
    target = doc
    for key in leaf[:-1]:
        target = target[key]
    target[leaf[-1]] = junk
    if leaf[-1] in ("x", "theta", "yaw") and junk == -1.0:
        try:
            map_from_dict(doc)
        except MapError:
            pass
        return
    with pytest.raises(MapError):
        map_from_dict(doc)


# --- named maps ----------------------------------------------------------------------------------


def test_named_maps_load_and_are_feasible():
    names = named_maps()
    assert names == tuple(f"paper_{i}" for i in range(1, 6))
    for name in names:
        spec = load_map(name)
        assert spec.name == name
        x0, y0, x1, y1 = spec.room
        assert 2.5 <= x1 - x0 <= 4.0 and 2.5 <= y1 - y0 <= 4.0
        for o in spec.obstacles:
            assert isinstance(o, BoxObstacle) and 0.3 <= o.height <= 0.6
        result = pair_path_search(spec)
        assert result.feasible, (name, result.reason)
        straight = math.hypot(spec.goal.x - spec.start.x, spec.goal.y - spec.start.y)
        assert 1.8 <= straight <= 3.0, name
        assert result.length >= straight


def test_named_dynamic_map_stays_feasible_after_the_move():
    spec = load_map("paper_5")
    assert spec.moving
    t_after = max(m.time_s for m in spec.moving) + 1.0
    before = pair_path_search(spec)
    after = pair_path_search(spec, time_s=t_after)
    assert before.feasible and after.feasible
    assert after.length > before.length  # the move closes the shorter route


def test_named_maps_are_tight_for_the_rigid_pair():
    # narrowing paper_1's doorway by 10 cm makes it infeasible for the rigid pair
    spec = load_map("paper_1")
    left, right = spec.obstacles[0], spec.obstacles[1]
    narrowed = (
        BoxObstacle(left.x + 0.05, left.y, left.size_x + 0.1, left.size_y, left.height),
        BoxObstacle(right.x - 0.05, right.y, right.size_x + 0.1, right.size_y, right.height),
        *spec.obstacles[2:],
    )
    assert not pair_path_exists(dataclasses.replace(spec, obstacles=narrowed))


# --- feasibility and generator -------------------------------------------------------------------


def test_wall_across_room_is_infeasible():
    wall = BoxObstacle(2.0, 2.0, 0.2, 4.0, 0.5)
    spec = _simple_map(obstacles=(wall,), start=Pose2D(1.0, 1.0, math.pi / 2))
    result = pair_path_search(spec)
    assert not result.feasible and result.steps == -1 and result.path == ()
    assert "no lattice path" in result.reason
    # a gap wide enough for the pair turned sideways reopens it
    parts = (BoxObstacle(2.0, 0.9, 0.2, 1.8, 0.5), BoxObstacle(2.0, 3.4, 0.2, 1.2, 0.5))
    assert pair_path_exists(_simple_map(obstacles=parts, start=Pose2D(1.0, 1.0, math.pi / 2)))


def _interpolate(a: Pose2D, b: Pose2D, n: int) -> list[Pose2D]:
    dth = math.remainder(b.theta - a.theta, 2 * math.pi)
    return [
        Pose2D(a.x + t * (b.x - a.x), a.y + t * (b.y - a.y), a.theta + t * dth)
        for t in np.linspace(0.0, 1.0, n)
    ]


@pytest.mark.parametrize("name", ["paper_1", "paper_2", "paper_3", "paper_4", "paper_5"])
def test_lattice_path_is_collision_free_in_continuous_motion(name):
    # the conservative check's claim, verified with exact geometry on densely sampled motion
    spec = load_map(name)
    result = pair_path_search(spec)
    x0, y0, x1, y1 = spec.room
    for a, b in zip(result.path[:-1], result.path[1:], strict=True):
        for pose in _interpolate(a, b, 9):
            assert spec.footprint_collisions(pose) == [], (name, pose)
            pts = np.concatenate(pair_footprint(pose))
            assert pts[:, 0].min() >= x0 and pts[:, 0].max() <= x1
            assert pts[:, 1].min() >= y0 and pts[:, 1].max() <= y1


def test_path_poses_are_collision_free_and_connected():
    spec = load_map("paper_3")
    result = pair_path_search(spec)
    assert result.path[0] == spec.start and result.path[-1] == spec.goal
    for pose in result.path:
        assert spec.footprint_collisions(pose) == []
    steps = np.diff([(p.x, p.y) for p in result.path[1:-1]], axis=0)
    assert np.all(np.abs(steps) <= 0.05 + 1e-9)


def test_generator_is_deterministic_and_feasible():
    assert generate_cluttered_map(7) == generate_cluttered_map(7)
    assert generate_cluttered_map(7) != generate_cluttered_map(8)
    for seed in range(20):
        spec = generate_cluttered_map(seed)
        assert spec.obstacles and spec.room == (0.0, 0.0, 4.0, 4.0)
        assert pair_path_exists(spec)


def test_generator_gives_up_with_map_error():
    crowded = GeneratorOptions(
        room_size=(1.0, 1.0), min_start_goal_distance=0.0, obstacle_count=(1, 1), max_tries=3
    )
    with pytest.raises(MapError, match="no feasible map found in 3 tries"):
        generate_cluttered_map(0, crowded)
    with pytest.raises(MapError, match="cylinder_fraction"):
        GeneratorOptions(cylinder_fraction=2.0)


# --- ROS map_server loader -----------------------------------------------------------------------


def test_ros_loader_tb3_sandbox():
    spec = load_ros_map(TB3)
    assert spec.room == pytest.approx((-10.0, -10.0, -10.0 + 384 * 0.05, -10.0 + 384 * 0.05))
    assert 10 <= len(spec.obstacles) <= 400
    occupied, unknown, res, origin = read_ros_cells(TB3)
    assert occupied.shape == (384, 384) and res == 0.05 and origin == (-10.0, -10.0)
    blocked = occupied | unknown
    grid = spec.occupancy_grid(resolution=res, walls=False)
    assert grid.shape == blocked.shape
    agreement = np.count_nonzero(grid.occupied & blocked) / np.count_nonzero(grid.occupied | blocked)
    assert agreement >= 0.99
    # image row 0 is the top: the top-left image pixel is the grid's last row
    image, _ = read_pgm(DATA / "tb3_sandbox.pgm")
    assert np.array_equal(occupied[::-1], image == 0)
    # the default start and goal fit the pair, deterministically
    assert spec.footprint_collisions(spec.start) == []
    assert load_ros_map(TB3) == spec


def test_ros_loader_occupied_only_and_given_poses():
    free_only = load_ros_map(TB3, unknown_as_occupied=False, start=Pose2D(-0.5, 0.5, 0.0))
    occupied, _, _, _ = read_ros_cells(TB3)
    grid = free_only.occupancy_grid(resolution=0.05, walls=False)
    assert np.array_equal(grid.occupied, occupied)
    assert free_only.start == Pose2D(-0.5, 0.5, 0.0)


def _ros_copy(tmp: Path, mutate=None, image_bytes: bytes | None = None) -> Path:
    data = yaml.safe_load(TB3.read_text())
    if mutate is not None:
        mutate(data)
    path = tmp / "map.yaml"
    path.write_text(yaml.safe_dump(data))
    if image_bytes is None:
        shutil.copy(DATA / "tb3_sandbox.pgm", tmp / "tb3_sandbox.pgm")
    else:
        (tmp / "tb3_sandbox.pgm").write_bytes(image_bytes)
    return path


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda d: d.pop("image"), r"missing key 'image'"),
        (lambda d: d.pop("resolution"), r"missing key 'resolution'"),
        (lambda d: d.pop("origin"), r"missing key 'origin'"),
        (lambda d: d.update(resolution=-0.05), r"'resolution' must be > 0"),
        (lambda d: d.update(resolution="fine"), r"'resolution' must be a finite number"),
        (lambda d: d.update(origin=[0, 0]), r"'origin' must be a list \[x, y, yaw\]"),
        (lambda d: d.update(free_thresh=0.9), r"0 <= free_thresh < occupied_thresh <= 1"),
        (lambda d: d.update(mode="fancy"), r"'mode' must be one of trinary, scale, raw"),
        (lambda d: d.update(negate=2), r"'negate' must be 0 or 1"),
        (lambda d: d.update(image="missing.pgm"), r"cannot read the PGM image"),
    ],
)
def test_ros_malformed_yaml(tmp_path, mutate, match):
    with pytest.raises(MapError, match=match):
        load_ros_map(_ros_copy(tmp_path, mutate))


def test_ros_malformed_pgm(tmp_path):
    good = (DATA / "tb3_sandbox.pgm").read_bytes()
    cases = {
        good[: len(good) // 2]: "truncated PGM",
        b"P5\n384 384\n": "PGM header truncated",
        b"P6\n2 2\n255\n" + bytes(12): "not a PGM image",
        b"P5\n-2 2\n255\n" + bytes(4): "bad PGM header",
        b"P5\nab 2\n255\n" + bytes(4): "malformed PGM header",
        b"P2\n2 2\n255\n1 2 3\n": "truncated PGM",
        b"P2\n2 2\n9\n1 2 3 12\n": r"values must lie in 0\.\.9",
    }
    for content, match in cases.items():
        with pytest.raises(MapError, match=match):
            load_ros_map(_ros_copy(tmp_path, image_bytes=content))


def test_ros_ascii_pgm_and_negate(tmp_path):
    # a 6 x 8 map: free everywhere, one occupied pixel at the top-left corner
    pixels = np.full((6, 8), 254, dtype=int)
    pixels[0, 0] = 0
    body = "\n".join(" ".join(str(v) for v in row) for row in pixels)
    (tmp_path / "tiny.pgm").write_text(f"P2\n# comment\n8 6\n255\n{body}\n")
    meta = {"image": "tiny.pgm", "resolution": 0.5, "origin": [0.0, 0.0, 0.0]}
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump(meta))
    occupied, unknown, _, _ = read_ros_cells(tmp_path / "tiny.yaml")
    assert occupied.sum() == 1 and occupied[5, 0] and not unknown.any()
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump({**meta, "negate": 1}))
    occupied, _, _, _ = read_ros_cells(tmp_path / "tiny.yaml")
    assert occupied.sum() == 47 and not occupied[5, 0]


def test_ros_png_with_alpha_and_scale_mode(tmp_path):
    import cv2

    bgra = np.full((4, 5, 4), 255, dtype=np.uint8)
    bgra[1, 2, :3] = 0  # black: occupied
    bgra[3, 4, 3] = 0  # transparent: unknown
    bgra[0, 0, :3] = 100  # p = 0.61: unknown in trinary (0.65), occupied in scale with 0.6
    cv2.imwrite(str(tmp_path / "m.png"), bgra)
    meta = {"image": "m.png", "resolution": 0.1, "origin": [1.0, 2.0, 0.0]}
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(meta))
    occupied, unknown, _, origin = read_ros_cells(tmp_path / "m.yaml")
    assert origin == (1.0, 2.0)
    assert occupied.sum() == 1 and occupied[2, 2]
    assert unknown.sum() == 2 and unknown[0, 4] and unknown[3, 0]
    meta.update(mode="scale", occupied_thresh=0.6)
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(meta))
    occupied, unknown, _, _ = read_ros_cells(tmp_path / "m.yaml")
    assert occupied[3, 0] and unknown.sum() == 1
    (tmp_path / "bad.png").write_bytes(b"not an image")
    (tmp_path / "m.yaml").write_text(yaml.safe_dump({**meta, "image": "bad.png"}))
    with pytest.raises(MapError, match="cannot decode the map image"):
        read_ros_cells(tmp_path / "m.yaml")


@FUZZ
@given(header=st.sampled_from([b"P5\n384 384\n255\n", b"P5 ", b"P2\n", b""]), junk=st.binary(max_size=64))
def test_fuzzed_pgm_raises_map_error(header, junk):
    with tempfile.TemporaryDirectory() as tmp:
        with pytest.raises(MapError):
            load_ros_map(_ros_copy(Path(tmp), image_bytes=header + junk))


@FUZZ
@given(
    key=st.sampled_from(["resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode"]),
    junk=_JUNK,
)
def test_fuzzed_ros_yaml_raises_map_error(key, junk):
    with tempfile.TemporaryDirectory() as tmp:
        path = _ros_copy(Path(tmp), lambda d: d.update({key: junk}))
        try:
            load_ros_map(path)
        except MapError:
            return
        # the only junk that leaves a valid map: negate as a boolean, a 3-list origin (x, y, yaw)
        valid_negate = key == "negate" and isinstance(junk, bool)
        valid_origin = key == "origin" and isinstance(junk, list) and len(junk) == 3
        assert valid_negate or valid_origin, (key, junk)
