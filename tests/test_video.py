"""The demo video: options, layout, compositor, top-down overlays, the views, and an episode's MP4."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envs.errors import ConfigError
from envs.video import (
    MIN_SIZE,
    MappedGrid,
    Overlay,
    TopDownView,
    VideoOptions,
    compose,
    draw_overlay,
    frame_layout,
    parse_size,
)

SIZES = [(320, 240), (640, 480), (1280, 720), (1920, 1080), (800, 800)]


def _rects(layout):
    return [layout.follow, layout.top_down, layout.legend, *layout.heads]


@pytest.mark.parametrize("size", SIZES)
def test_the_panels_tile_the_frame_without_overlapping(size):
    layout = frame_layout(size)
    w, h = size
    covered = np.zeros((h, w), dtype=int)
    for r in _rects(layout):
        assert r.w > 0 and r.h > 0 and r.x >= 0 and r.y >= 0 and r.x + r.w <= w and r.y + r.h <= h
        covered[r.region()] += 1
    assert covered.max() == 1  # no two panels share a pixel
    t = layout.top_down
    assert t.w == t.h and t.x + t.w == w and t.y == 0  # square, top right
    assert layout.follow.h == h and layout.follow.x == 0 and layout.follow.w == w - t.w
    for head in layout.heads:
        assert head.y >= t.h and abs(head.w / head.h - 4 / 3) < 0.05
    assert layout.heads[0].x + layout.heads[0].w == layout.heads[1].x


def test_a_wide_frame_gives_the_right_column_40_percent():
    assert frame_layout((1280, 720)).top_down.w == 496  # the height bounds it: 496 + 36 + 186 <= 720
    assert frame_layout((2000, 2000)).top_down.w == 800


def _solid(colour, shape):
    return np.broadcast_to(np.array(colour, np.uint8), (*shape, 3)).copy()


def test_compose_puts_each_image_in_its_panel():
    layout = frame_layout((1280, 720))
    follow = _solid((200, 0, 0), (720, 784))
    top = _solid((0, 200, 0), (496, 496))
    heads = (_solid((0, 0, 200), (240, 320)), _solid((200, 200, 0), (240, 320)))  # resized to the insets
    frame = compose(layout, follow, top, heads, "caption")
    assert frame.shape == (720, 1280, 3) and frame.dtype == np.uint8
    for rect, colour in zip(
        (layout.follow, layout.top_down, *layout.heads),
        ((200, 0, 0), (0, 200, 0), (0, 0, 200), (200, 200, 0)),
        strict=True,
    ):
        centre = frame[rect.y + rect.h // 2, rect.x + rect.w // 2]
        np.testing.assert_array_equal(centre, colour)
    assert (frame[8:30, 8:60] == 255).any()  # the caption's white text over the follow camera
    legend = frame[layout.legend.region()]
    assert len(np.unique(legend.reshape(-1, 3), axis=0)) > 5  # the colour key is drawn


def test_compose_rejects_a_missing_head_image():
    layout = frame_layout((640, 480))
    with pytest.raises(ValueError):
        compose(layout, _solid((0, 0, 0), (1, 1)), _solid((0, 0, 0), (1, 1)), (_solid((0, 0, 0), (1, 1)),))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"fps": 0}, "fps"),
        ({"fps": float("nan")}, "fps"),
        ({"fps": 500}, "fps"),
        ({"speed": -1.0}, "speed"),
        ({"size": (641, 480)}, "even"),
        ({"size": (300, 200)}, "at least 320x240"),
        ({"size": (480, 640)}, "width at least the height"),
        ({"still_s": -1.0}, "still_s"),
    ],
)
def test_bad_video_options_are_named(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        VideoOptions(**kwargs)


def test_sizes_parse_as_width_x_height():
    assert parse_size("1280x720") == (1280, 720) and parse_size("640X480") == (640, 480)
    for bad in ("1280", "1280x", "axb", "1280*720"):
        with pytest.raises(ConfigError, match="WIDTHxHEIGHT"):
            parse_size(bad)
    assert VideoOptions(size=MIN_SIZE).size == MIN_SIZE


def test_the_top_down_view_centres_the_room_north_up():
    view = TopDownView((0.0, 0.0, 4.0, 2.0), 400, margin=0.0)
    assert view.scale == pytest.approx(100.0)
    np.testing.assert_allclose(view.to_pixels(np.array([2.0, 1.0])), [200, 200])
    np.testing.assert_allclose(view.to_pixels(np.array([[0.0, 2.0], [4.0, 0.0]])), [[0, 100], [400, 300]])
    xs, ys = view.pixel_centres()
    assert xs[0, 0] == pytest.approx(0.005) and ys[0, 0] == pytest.approx(3.0 - 0.005)  # row 0 is north


def test_a_grid_lookup_follows_its_frame():
    occupied = np.zeros((4, 4), dtype=bool)
    occupied[1, 2] = True  # the cell centred at (2.5, 1.5) of its frame
    grid = MappedGrid(occupied, np.ones((4, 4), bool), 1.0, (0.0, 0.0), (10.0, 0.0, math.pi / 2))
    # the frame turned a quarter left at (10, 0): its point (2.5, 1.5) is the world's (8.5, 2.5)
    occ, known = grid.lookup(np.array([8.5, 12.0, 9.5]), np.array([2.5, 2.5, 0.5]))
    np.testing.assert_array_equal(occ, [True, False, False])
    np.testing.assert_array_equal(known, [True, False, True])


def test_the_overlay_draws_the_grid_the_plan_and_the_footprints_where_they_are():
    view = TopDownView((0.0, 0.0, 4.0, 4.0), 400, margin=0.0)  # 100 px/m
    image = np.full((400, 400, 3), 128, np.uint8)
    occupied = np.zeros((40, 40), dtype=bool)
    occupied[30:32, 5:7] = True  # x 0.5..0.7, y 3.0..3.2
    grid = MappedGrid(occupied, np.zeros_like(occupied), 0.1, (0.0, 0.0), (0.0, 0.0, 0.0))
    square = np.array([[2.5, 0.5], [3.5, 0.5], [3.5, 1.5], [2.5, 1.5]])
    overlay = Overlay(plan=np.array([[0.5, 2.0], [3.5, 2.0]]), footprints=(square,), grid=grid)
    draw_overlay(image, view, overlay)
    grey = np.array([128, 128, 128])
    assert image[90, 60, 0] > 160 and image[90, 60, 1] < 100  # the mapped cell: magenta
    assert image[200, 200, 2] > 200 and image[200, 200, 0] < 100  # the plan at y = 2: cyan
    assert image[250, 300, 0] > 200 and image[250, 300, 2] < 100  # the footprint's top edge (y = 1.5): yellow
    np.testing.assert_array_equal(image[300, 300], grey)  # the footprint's inside: left as it was
    np.testing.assert_array_equal(image[350, 50], grey)


@pytest.fixture(scope="module")
def paper_env():
    from envs import cotransport_v1

    env = cotransport_v1.parallel_env(map="paper_1", max_cycles=50)
    obs, infos = env.reset(seed=0)
    yield env, obs, infos
    env.close()


def test_the_views_colour_obstacles_and_leave_the_head_cameras_alone(paper_env):
    from envs.video_render import DemoViews

    env, obs, infos = paper_env
    before = env.render_camera("r1/head_camera", 320, 240)
    matids, rgba = env.model.geom_matid.copy(), env.model.geom_rgba.copy()
    views = DemoViews(env.model, env.map.room, frame_layout((640, 480)))
    try:
        top = views.top_down(env.data)
        follow = views.follow(env.data, np.asarray(infos["r1"]["table_pose"]))
    finally:
        views.close()
    np.testing.assert_array_equal(env.model.geom_matid, matids)  # the env's model is not changed
    np.testing.assert_array_equal(env.model.geom_rgba, rgba)
    np.testing.assert_array_equal(env.render_camera("r1/head_camera", 320, 240), before)
    assert follow.shape == (480, 640 - 256, 3) and follow.std() > 10
    px = views.view.to_pixels(np.array([[0.71, 1.75], [1.0, 2.4]])).round().astype(int)  # a box, floor
    box, floor = top[px[0, 1], px[0, 0]].astype(int), top[px[1, 1], px[1, 0]].astype(int)
    assert box[0] > box[1] + 60 > box[2] + 60  # orange
    assert np.abs(floor - floor.mean()).max() < 10 and floor.mean() > 180  # plain light grey
    assert np.abs(box - floor).sum() > 150


def test_an_episode_video_draws_the_policy_state_and_changes_none_of_it(tmp_path, paper_env):
    from baseline.policy import ScriptedPolicy, ScriptedPolicyOptions
    from evaluation.video import EpisodeVideo, policy_overlay

    env, obs, infos = paper_env
    policy = ScriptedPolicy.for_env(env, ScriptedPolicyOptions(initial_head_scan=False))
    policy.reset(obs, {a: env.reference_segmentation(a) for a in env.agents})
    for _ in range(20):
        obs, _, _, _, infos = env.step(policy.act(obs))
    frame_pose = np.array([0.0, 0.0, 0.0])
    grid, pair = policy.mapper.grid(), policy.pair_estimate()
    overlay = policy_overlay(policy, frame_pose)
    assert overlay.grid is not None and overlay.grid.occupied.any()
    assert not np.shares_memory(overlay.grid.occupied, policy.mapper.grid().occupied)
    overlay.grid.occupied[:] = False  # the drawing's copy: the policy's map is not touched
    options = VideoOptions(fps=10, size=(640, 360), still_s=0.0)
    video = EpisodeVideo(tmp_path / "v.mp4", env, options, "paper_1")
    try:
        image = video.frame(env.data, obs, infos["r1"], policy, frame_pose)
        video.record(env.data, obs, infos["r1"], policy, frame_pose)
    finally:
        video.close()
    assert image.shape == (360, 640, 3)
    np.testing.assert_array_equal(policy.mapper.grid().occupied, grid.occupied)
    for a, b in zip(policy.pair_estimate(), pair, strict=True):
        np.testing.assert_array_equal(a, b)
    assert video.frames == 1 and video.still == tmp_path / "v.png" and video.still.exists()
    assert (tmp_path / "v.mp4").stat().st_size > 0


def test_run_episode_writes_the_video_at_its_frame_rate(tmp_path):
    import imageio.v2 as imageio

    from evaluation.episode import run_episode

    path = tmp_path / "straight.mp4"
    options = VideoOptions(fps=10, size=(320, 240), still_s=1.0)
    run_episode("configs/maps/straight.yaml", 0, max_seconds=2.0, video=path, progress=False,
                video_options=options)  # fmt: skip
    frames = imageio.mimread(path)
    assert len(frames) == 20 and frames[0].shape == (240, 320, 3)  # 2 s at 10 frames per second
    assert path.with_suffix(".png").exists()
