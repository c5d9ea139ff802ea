import numpy as np
import pytest

from baseline.perception.errors import PerceptionConfigError, PerceptionInputError
from baseline.perception.mapping import (
    Footprint,
    MappingOptions,
    OccupancyMapper,
    fuse_grids,
    pair_footprints,
)
from baseline.perception.synthetic import K, camera_pose, floor_texture, render_floor

BOX = (1.0, -0.2, 1.3, 0.1, 0.3)  # x0, y0, x1, y1, height
RES = 0.05
ORIGIN = (-0.5, -1.5)
SHAPE = (60, 80)  # 3 m x 4 m


@pytest.fixture(scope="module")
def tex():
    return floor_texture(np.random.default_rng(0))


def _cells(box):
    x0, y0, x1, y1, _ = box
    c0, c1 = int((x0 - ORIGIN[0]) / RES), int(np.ceil((x1 - ORIGIN[0]) / RES))
    r0, r1 = int((y0 - ORIGIN[1]) / RES), int(np.ceil((y1 - ORIGIN[1]) / RES))
    truth = np.zeros(SHAPE, bool)
    truth[r0:r1, c0:c1] = True
    return truth


def _views(tex, boxes):
    for x in (0.0, 0.1, 0.2):
        T = camera_pose(x, 0.0, 0.0, height=0.45, pitch=0.5)
        _, depth = render_floor(tex, T, boxes)
        yield depth, T


def test_box_is_mapped_and_floor_is_free(tex):
    mapper = OccupancyMapper(SHAPE, ORIGIN)
    for depth, T in _views(tex, (BOX,)):
        up = mapper.update(depth, K, T)
        assert up.n_obstacle > 0 and up.n_ground > 0
    grid = mapper.grid()
    truth = _cells(BOX)
    occ = grid.occupied
    assert occ.any()
    near = truth.copy()  # faces lie on cell borders: allow one cell
    near[1:] |= truth[:-1]
    near[:-1] |= truth[1:]
    near[:, 1:] |= near[:, :-1].copy()
    near[:, :-1] |= near[:, 1:].copy()
    assert (occ & near).sum() == occ.sum()  # precision: every obstacle cell is at the box
    # the visible face of the box (front row of cells) is found
    front_col = int((BOX[0] - ORIGIN[0]) / RES)
    assert occ[:, front_col][truth[:, front_col]].mean() > 0.8
    assert grid.known.sum() > 3 * occ.sum()
    assert not (grid.occupied & ~grid.known).any()


def test_footprints_exclude_the_pair(tex):
    mapper = OccupancyMapper(SHAPE, ORIGIN)
    fp = Footprint(1.15, -0.05, 0.0, 0.5, 0.5)  # covers the box
    for depth, T in _views(tex, (BOX,)):
        up = mapper.update(depth, K, T, exclude=[fp])
        assert up.n_excluded > 0
    assert not mapper.grid().occupied.any()
    fps = pair_footprints((0.0, 0.0, 0.0), (0.96, 0.0, np.pi))
    assert fps[2].contains(np.array([0.48]), np.array([0.0]))[0]
    assert not fps[2].contains(np.array([0.48]), np.array([0.3]))[0]


def test_log_odds_clears_a_removed_obstacle_and_grids_fuse(tex):
    opts = MappingOptions(mode="log_odds")
    mapper = OccupancyMapper(SHAPE, ORIGIN, opts)
    for depth, T in _views(tex, (BOX,)):
        mapper.update(depth, K, T)
    assert mapper.grid().occupied.any()
    for _ in range(5):
        for depth, T in _views(tex, ()):
            mapper.update(depth, K, T)
    assert not mapper.grid().occupied.any()  # deterministic would keep it
    a = OccupancyMapper(SHAPE, ORIGIN)
    b = OccupancyMapper(SHAPE, ORIGIN)
    views = list(_views(tex, (BOX,)))
    for depth, T in views[:2]:
        a.update(depth, K, T)
    for depth, T in views[1:]:
        b.update(depth, K, T)
    fused = fuse_grids([a.grid(), b.grid()])
    assert (fused.occupied == (a.grid().occupied | b.grid().occupied)).all()
    with pytest.raises(PerceptionInputError, match="share shape"):
        fuse_grids([a.grid(), OccupancyMapper((10, 10), ORIGIN).grid()])


def test_options_are_validated():
    with pytest.raises(PerceptionConfigError, match="obstacle_min_height"):
        MappingOptions(obstacle_min_height=1.0, obstacle_max_height=0.5)
    with pytest.raises(PerceptionConfigError, match="mode"):
        MappingOptions(mode="bayes")


def test_footprint_pixel_mask_hides_the_box_but_keeps_the_floor(tex):
    from baseline.perception.images import pinhole_intrinsics
    from baseline.perception.mapping import footprint_pixel_mask

    T = camera_pose(0.0, 0.0, 0.0, height=0.45, pitch=0.5)
    img, depth = render_floor(tex, T, (BOX,))
    fp = Footprint(1.15, -0.05, 0.0, 0.5, 0.5)
    keep = footprint_pixel_mask(depth, K, T, [fp])
    box_px = img == 200  # the renderer paints boxes 200
    assert box_px.any() and keep[box_px].mean() < 0.1  # only its lowest 2 cm count as floor
    assert keep[~box_px & np.isfinite(depth)].mean() > 0.95  # floor inside the footprint kept
    K2 = pinhole_intrinsics(45.0, 320, 240)
    assert K2[0, 2] == 159.5 and K2[1, 2] == 119.5
    assert K2[1, 1] == pytest.approx(120.0 / np.tan(np.radians(22.5)))


def test_pair_pixel_mask_matches_the_footprint_mask(tex):
    from baseline.perception.mapping import footprint_pixel_mask, pair_pixel_mask
    from baseline.perception.transforms import invert, make_transform

    T = camera_pose(0.0, 0.0, 0.0, height=0.45, pitch=0.5)  # chest at (0, 0), 0.3 m high
    chest = make_transform(np.eye(3), np.array([0.0, 0.0, 0.3]))
    _, depth = render_floor(tex, T, (BOX,))
    partner = (1.15, -0.05, np.pi)
    got = pair_pixel_mask(depth, K, invert(chest) @ T, 0.3, partner, margin=0.05)
    want = footprint_pixel_mask(depth, K, T, pair_footprints((0, 0, 0), partner, margin=0.05))
    assert (got == want).all() and not got.all()


def _reference_update(mapper, depth, K_, T, exclude):
    """The mapper's update in plain NumPy over whole arrays (the formulas the compiled loop runs)."""
    opts = mapper.options
    v, u = np.mgrid[0 : depth.shape[0] : opts.pixel_stride, 0 : depth.shape[1] : opts.pixel_stride]
    u, v = u.ravel(), v.ravel()
    z = depth[v, u]
    keep = np.isfinite(z) & (z >= opts.min_range) & (z <= opts.max_range)
    u, v, z = u[keep], v[keep], z[keep]
    pts = T[:3, :3] @ np.stack([(u - K_[0, 2]) / K_[0, 0] * z, (v - K_[1, 2]) / K_[1, 1] * z, z]) + T[:3, 3:4]
    px, py, pz = pts
    col = np.floor((px - mapper.origin[0]) / opts.resolution).astype(np.int64)
    row = np.floor((py - mapper.origin[1]) / opts.resolution).astype(np.int64)
    inside = (col >= 0) & (col < mapper.shape[1]) & (row >= 0) & (row < mapper.shape[0])
    band_ob = (pz >= opts.obstacle_min_height) & (pz <= opts.obstacle_max_height)
    band_gr = pz <= opts.ground_max_height
    use = inside & (band_ob | band_gr)
    hit = np.zeros(px.shape, bool)
    for fp in exclude:
        hit |= use & fp.contains(px, py)
    use &= ~hit
    occ = np.zeros(mapper.shape, bool)
    occ[row[use & band_ob], col[use & band_ob]] = True
    free = np.zeros(mapper.shape, bool)
    free[row[use & band_gr], col[use & band_gr]] = True
    free &= ~occ
    counts = (int(use.sum()), int((use & band_ob).sum()), int((use & band_gr).sum()), int(hit.sum()))
    return occ, free, counts


def test_compiled_update_matches_the_numpy_formulas(tex):
    rng = np.random.default_rng(3)
    mapper = OccupancyMapper(SHAPE, ORIGIN, MappingOptions(resolution=RES, mode="log_odds", pixel_stride=2))
    exclude = [Footprint(0.6, 0.1, 0.4, 0.5, 0.3), Footprint(1.1, -0.4, -0.2, 0.3, 0.6)]
    for depth, T in _views(tex, [BOX]):
        depth = depth.astype(np.float64)
        depth[rng.random(depth.shape) < 0.05] = np.nan  # holes
        hits0, free0, lo0 = mapper._hits.copy(), mapper._free.copy(), mapper._log_odds.copy()
        occ, free, counts = _reference_update(mapper, depth, K, T, exclude)
        out = mapper.update(depth, K, T, exclude)
        assert (out.n_points, out.n_obstacle, out.n_ground, out.n_excluded) == counts
        assert counts[1] > 0 and counts[2] > 0 and counts[3] > 0  # every branch exercised
        np.testing.assert_array_equal(mapper._hits - hits0, occ.astype(int))
        np.testing.assert_array_equal(mapper._free - free0, free.astype(int))
        o = mapper.options
        step = np.where(occ, o.log_odds_hit, np.where(free, o.log_odds_free, 0.0))
        expected = np.where(occ | free, np.clip(lo0 + step, -o.log_odds_clamp, o.log_odds_clamp), lo0)
        np.testing.assert_allclose(mapper._log_odds, expected, rtol=0, atol=1e-12)


def test_pixel_mask_matches_the_float64_formulas(tex):
    from baseline.perception.mapping import footprint_pixel_mask

    T = camera_pose(0.0, 0.0, 0.0, height=0.45, pitch=0.5)
    _, depth = render_floor(tex, T, [BOX])
    depth = depth.astype(np.float32)
    fps = [Footprint(1.15, -0.05, 0.3, 0.5, 0.5), Footprint(0.7, 0.3, -0.1, 0.2, 0.2)]
    mask = footprint_pixel_mask(depth, K, T, fps, min_height=0.02)
    h, w = depth.shape
    vv, uu = np.mgrid[0:h, 0:w]
    z = np.where(np.isfinite(depth), depth, 0.0).astype(float)
    pts = T[:3, :3] @ np.stack([(uu - K[0, 2]) / K[0, 0] * z, (vv - K[1, 2]) / K[1, 1] * z, z]).reshape(3, -1)
    pts += T[:3, 3:4]
    hidden = np.zeros(h * w, bool)
    for fp in fps:
        hidden |= fp.contains(pts[0], pts[1])
    hidden &= pts[2] > 0.02
    expected = ~hidden.reshape(h, w)
    assert 100 < (~expected).sum() < h * w - 100  # both kinds of pixel
    # float32 in the mask against float64 here: only pixels on a footprint's edge may differ.
    assert np.count_nonzero(mask != expected) <= 0.002 * h * w


def test_depth_median_keeps_noisy_faces_thin_and_the_floor_free(tex):
    rng = np.random.default_rng(1)
    views = list(_views(tex, (BOX,)))
    truth = _cells(BOX)
    front_col = int((BOX[0] - ORIGIN[0]) / RES)
    occupied = {}
    for median in (0, 5):
        mapper = OccupancyMapper(SHAPE, ORIGIN, MappingOptions(depth_median_px=median))
        for _ in range(20):
            for depth, T in views:  # 2 cm of noise at 1 m, growing with the square of the depth
                mapper.update(depth + rng.normal(0.0, 0.02, depth.shape) * depth**2, K, T)
        occupied[median] = mapper.grid().occupied
    filtered = occupied[5]
    assert filtered[truth[:, front_col], front_col].mean() > 0.8  # the face is still found
    assert not filtered[:, : front_col - 1].any()  # nothing mapped in front of it
    assert filtered.sum() < 4 * truth.sum()  # the face, the box's top and the cells behind it
    assert occupied[0].sum() > 5 * filtered.sum()  # unfiltered, the noisy floor rises into the band
    clean = OccupancyMapper(SHAPE, ORIGIN, MappingOptions(depth_median_px=5))
    for depth, T in views:  # exact depth: the filter loses nothing of the box
        clean.update(depth, K, T)
    assert clean.grid().occupied[truth[:, front_col], front_col].mean() > 0.8
    with pytest.raises(PerceptionConfigError, match="depth_median_px"):
        MappingOptions(depth_median_px=4)


def _bin(points, carve_height=0.0, min_cell_points=1, shape=(20, 60), origin=(-0.5, -0.5)):
    from baseline.perception._kernels import bin_points

    hits, free = np.zeros(shape, np.int32), np.zeros(shape, np.int32)
    log_odds = np.zeros(shape)
    bin_points(np.asarray(points, float).T.copy(), np.array(origin), RES, np.array([0.12, 0.8, 0.05]),
               np.zeros((0, 6)), hits, free, log_odds, np.array([0.85, -0.4, 5.0]),
               np.array([0.0, 0.0, 0.5]), carve_height, min_cell_points)  # fmt: skip
    return hits, free


def test_a_ray_carves_only_its_stretch_below_the_carve_height():
    # Camera at (0, 0, 0.5) m, a floor point at x = 2 m: the ray is below 0.12 m from x = 1.52 m.
    hits, free = _bin([(2.01, 0.01, 0.0)], carve_height=0.12)
    cols = np.flatnonzero(free[10])  # row of y = 0.01
    x = -0.5 + (cols + 0.5) * RES  # cell centres [m]
    assert hits.sum() == 0 and free.sum() == len(cols)  # one row only
    assert np.isclose(x.min(), 1.525) and np.isclose(x.max(), 2.025)  # [1.52, 2.01] by cells
    _, plain = _bin([(2.01, 0.01, 0.0)])
    assert plain.sum() == 1  # without carving only the point's own cell


def test_an_obstacle_point_is_not_carved_by_its_own_ray_and_a_high_ray_carves_nothing():
    hits, free = _bin([(1.01, 0.01, 0.3), (2.01, 0.01, 0.3)], carve_height=0.12)
    assert hits.sum() == 2 and free.sum() == 0  # both rays stay above 0.12 m


def test_stray_obstacle_points_below_min_cell_points_are_no_hit():
    face = [(1.01, 0.01 + 0.001 * k, 0.2) for k in range(5)]  # five points in one cell
    stray = [(0.51, 0.21, 0.2)]
    hits, free = _bin(face + stray, min_cell_points=3)
    assert hits.sum() == 1 and hits[10, 30] == 1  # the face's cell, not the stray's
    assert free.sum() == 0  # an obstacle point below the count is no free evidence either
    hits, _ = _bin(face + stray, min_cell_points=1)
    assert hits.sum() == 2


def test_point_counts_and_carving_thin_noisy_faces_and_keep_them(tex):
    views = list(_views(tex, (BOX,)))
    truth = _cells(BOX)
    front_col = int((BOX[0] - ORIGIN[0]) / RES)
    occupied = {}
    for carve, points in ((0.0, 1), (0.0, 3), (0.1, 1)):
        rng = np.random.default_rng(2)
        opts = MappingOptions(obstacle_min_height=0.12, ground_max_height=0.05, mode="log_odds",
                              carve_height=carve, min_cell_points=points)  # fmt: skip
        mapper = OccupancyMapper(SHAPE, ORIGIN, opts)
        for _ in range(10):
            for depth, T in views:  # 4 cm at 1 m, growing with the square of the depth
                mapper.update(depth + rng.normal(0.0, 0.04, depth.shape) * depth**2, K, T)
        occupied[carve, points] = grid = mapper.grid().occupied
        assert grid[truth[:, front_col], front_col].mean() > 0.8  # the face is kept
    plain = occupied[0.0, 1].sum()
    assert plain > 3 * truth.sum()  # the noise thickens the box
    assert occupied[0.0, 3].sum() < 0.5 * plain  # stray points are no hits
    assert occupied[0.1, 1].sum() < 0.85 * plain  # the floor's rays clear some
    with pytest.raises(PerceptionConfigError, match="carve_height"):
        MappingOptions(carve_height=1.0)
    with pytest.raises(PerceptionConfigError, match="min_cell_points"):
        MappingOptions(min_cell_points=0)
