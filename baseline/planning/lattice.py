"""State lattice of the robot-table-robot system: discretisation and motion primitives (Sec. 2.2).

Discrete state ``(i, j, k, a, b)``: robot 1's pelvis at the centre of cell ``(i, j)``, its heading
``k * 2 pi / K`` and the relative angles ``rel_ob = a * dtheta``, ``rel_r2 = b * dtheta`` with
``|a|, |b| <= joint_limit_steps`` (the arms' range), ``dtheta = 2 pi / K``. See
:mod:`baseline.planning.footprint` for the meaning of the relative angles.

Motion primitives (Fig. 5), for every heading and pair of relative angles:

* translations (a): forward, backward, sideways left/right, the four diagonals and short
  forward/backward steps for fine alignment;
* rotations (b) by one heading step about robot 1's pelvis, robot 2's pelvis and the table centre;
* pivot motions (c, d) with robot 1 standing still: one relative angle changes by one step
  (``pivot_object``, ``pivot_r2``), both change with the same sign (C-turn: the chain bends into a C)
  or with opposite signs (S-turn: robot 2 keeps robot 1's heading and shifts sideways).

Ends that leave the lattice (rotations about robot 2 or the table centre) are snapped to the nearest
cell; the snapping residual is spread linearly over the motion, so the swept cells and the timed
trajectory describe the motion that is actually executed.

Each primitive stores its end offset, its cost ``g`` of Eq. 3 [s] (difficulty factor included, before
the cell-cost factor of Eq. 4), the cells of the start footprint and the cells swept beyond it by the
whole system (both robots and the table). Primitives are computed for a quarter of the headings and
rotated by multiples of 90 degrees, which maps lattice cells onto lattice cells exactly.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from baseline.planning._raster import raster_rectangles
from baseline.planning.errors import InvalidOptions
from baseline.planning.footprint import FootprintOptions, footprint_rectangles, system_poses

TRANSLATE, ROTATE_R1, ROTATE_OBJECT, ROTATE_R2, PIVOT = 0, 1, 2, 3, 4
"""Primitive kinds."""


@dataclass(frozen=True)
class DifficultyFactors:
    """Difficulty factors DF of Table 1 (dimensionless), plus the classes the table leaves open.

    Attributes:
        forward: forward translation.
        turn_in_place: rotations about a robot or the table centre.
        backward: backward translation.
        sideways: sideways translation.
        diagonal: forward diagonal translation.
        backward_diagonal: backward diagonal (not in Table 1; set to the backward class).
        pivot: pivot motions, C-turns and S-turns (not in Table 1; set to the turn class).
    """

    forward: float = 1.0
    turn_in_place: float = 2.0
    backward: float = 3.0
    sideways: float = 2.0
    diagonal: float = 1.0
    backward_diagonal: float = 3.0
    pivot: float = 2.0

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not value >= 1.0:
                raise InvalidOptions(f"DifficultyFactors.{name} must be >= 1, got {value}")


@dataclass(frozen=True)
class LatticeOptions:
    """Discretisation and primitive set of the lattice.

    Attributes:
        resolution: cell size, equal to the costmap's [m].
        num_headings: number K of headings of robot 1 (a multiple of 4).
        joint_limit_steps: largest ``|a|`` and ``|b|`` (relative angles, in heading steps); the
            default, one step of 22.5 deg, stays within the Nao arms' small workspace.
        step_length: nominal length of a translation primitive [m].
        short_steps: include one-cell forward/backward steps.
        diagonals: include diagonal translations (needs K a multiple of 8).
        pivots: include pivot motions, C-turns and S-turns.
        v1_max: robot 1's maximal linear velocity used in Eq. 3 [m/s].
        v2_max: robot 2's maximal linear velocity used in Eq. 3 [m/s].
        difficulty: difficulty factors (Table 1).
    """

    resolution: float = 0.025
    num_headings: int = 16
    joint_limit_steps: int = 1
    step_length: float = 0.10
    short_steps: bool = True
    diagonals: bool = True
    pivots: bool = True
    v1_max: float = 0.05
    v2_max: float = 0.05
    difficulty: DifficultyFactors = field(default_factory=DifficultyFactors)

    def __post_init__(self) -> None:
        if not self.resolution > 0.0:
            raise InvalidOptions(f"LatticeOptions.resolution must be > 0, got {self.resolution}")
        if self.num_headings < 4 or self.num_headings % 4:
            raise InvalidOptions(
                f"LatticeOptions.num_headings must be a positive multiple of 4, got {self.num_headings}"
            )
        if self.diagonals and self.num_headings % 8:
            raise InvalidOptions("LatticeOptions.diagonals needs num_headings a multiple of 8")
        if self.joint_limit_steps < 0:
            raise InvalidOptions("LatticeOptions.joint_limit_steps must be >= 0")
        if not self.step_length >= self.resolution:
            raise InvalidOptions("LatticeOptions.step_length must be >= resolution")
        if not (self.v1_max > 0.0 and self.v2_max > 0.0):
            raise InvalidOptions("LatticeOptions.v1_max and v2_max must be > 0")

    @property
    def heading_step(self) -> float:
        """Angle between consecutive headings, also the relative-angle step [rad]."""
        return 2.0 * math.pi / self.num_headings

    @property
    def num_joint_values(self) -> int:
        """Number of values of each relative angle index."""
        return 2 * self.joint_limit_steps + 1

    @property
    def num_joint_combos(self) -> int:
        """Number of ``(a, b)`` pairs."""
        return self.num_joint_values**2

    def joint_combo(self, a: int, b: int) -> int:
        """Index of the relative-angle pair ``(a, b)``."""
        n = self.joint_limit_steps
        return (a + n) * self.num_joint_values + (b + n)

    def joint_pair(self, combo: int) -> tuple[int, int]:
        """Relative-angle pair ``(a, b)`` of a combo index."""
        n = self.joint_limit_steps
        return combo // self.num_joint_values - n, combo % self.num_joint_values - n

    @property
    def nominal_combo(self) -> int:
        """Combo index of the nominal carrying configuration (``a = b = 0``)."""
        return self.joint_combo(0, 0)


@dataclass(frozen=True)
class _Spec:
    label: str
    kind: int
    tvec: tuple[int, int] = (0, 0)
    direction: int = 0
    da: int = 0
    db: int = 0
    df: float = 1.0


@dataclass(frozen=True, eq=False)
class PrimitiveTable:
    """Precomputed primitives for every heading and relative-angle pair (read-only arrays).

    Primitive ``p`` of combo ``c = k * num_joint_combos + ab`` is ``comb_ptr[c] + slot``.

    Attributes:
        options: lattice options.
        footprint: footprint options.
        labels: primitive label names; ``label[p]`` indexes it.
        max_slots: largest number of primitives of a combo.
        comb_ptr: ``(C + 1,)`` start of each combo's primitives.
        di: end cell offset along x of each primitive [cells].
        dj: end cell offset along y [cells].
        nk: heading index after the primitive.
        nab: relative-angle combo after the primitive.
        cost: Eq. 3 cost ``g`` with the difficulty factor, before the cell-cost factor [s].
        label: label index.
        kind: primitive kind (``TRANSLATE`` ... ``PIVOT``).
        tvec: translation vector [cells] (translations only).
        direction: rotation sense +1 / -1 (rotations only).
        dab: relative-angle changes ``(da, db)`` [steps] (pivot motions only).
        residual: snapping residual of robot 1's end position [m].
        swept_ptr: ``(P + 1,)`` start of each primitive's swept cells.
        swept: ``(S, 2)`` cells swept beyond the start footprint, relative to the start cell.
        fp_ptr: ``(C + 1,)`` start of each combo's footprint cells.
        fp: ``(F, 2)`` footprint cells of each combo, relative to robot 1's cell.
    """

    options: LatticeOptions
    footprint: FootprintOptions
    labels: tuple[str, ...]
    max_slots: int
    comb_ptr: np.ndarray
    di: np.ndarray
    dj: np.ndarray
    nk: np.ndarray
    nab: np.ndarray
    cost: np.ndarray
    label: np.ndarray
    kind: np.ndarray
    tvec: np.ndarray
    direction: np.ndarray
    dab: np.ndarray
    residual: np.ndarray
    swept_ptr: np.ndarray
    swept: np.ndarray
    fp_ptr: np.ndarray
    fp: np.ndarray

    @property
    def num_primitives(self) -> int:
        """Total number of primitives over all combos."""
        return int(self.di.size)

    def combo(self, k: int, ab: int) -> int:
        """Combo index of heading ``k`` and relative-angle combo ``ab``."""
        return k * self.options.num_joint_combos + ab

    def footprint_cells(self, k: int, ab: int) -> np.ndarray:
        """Footprint cells ``(F, 2)`` of a discrete state, relative to robot 1's cell."""
        c = self.combo(k, ab)
        return self.fp[self.fp_ptr[c] : self.fp_ptr[c + 1]]

    def swept_cells(self, p: int) -> np.ndarray:
        """All cells ``(S, 2)`` touched by primitive ``p`` (start footprint included)."""
        c = int(np.searchsorted(self.comb_ptr, p, side="right") - 1)
        extra = self.swept[self.swept_ptr[p] : self.swept_ptr[p + 1]]
        return np.concatenate([self.fp[self.fp_ptr[c] : self.fp_ptr[c + 1]], extra])

    @property
    def max_reach(self) -> int:
        """Largest ``|offset|`` of any footprint or swept cell or end offset [cells]."""
        parts = [
            np.abs(self.fp).max(initial=0),
            np.abs(self.swept).max(initial=0),
            np.abs(self.di).max(initial=0),
            np.abs(self.dj).max(initial=0),
        ]
        return int(max(parts))

    def motion(self, p: int, start_config: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Continuous configurations along primitive ``p``.

        Args:
            p: primitive index.
            start_config: start configuration ``(5,)`` (see :mod:`baseline.planning.footprint`).
            t: phases in [0, 1], shape ``(N,)``.

        Returns:
            Configurations ``(N, 5)``; at ``t = 1`` robot 1 is exactly on its end cell.
        """
        cfg = _exact_motion(
            int(self.kind[p]),
            tuple(self.tvec[p]),
            int(self.direction[p]),
            tuple(self.dab[p]),
            np.asarray(start_config, float),
            np.asarray(t, float),
            self.options,
            self.footprint,
        )
        cfg[:, 0:2] += np.asarray(t, float)[:, None] * self.residual[p][None, :]
        return cfg


def _exact_motion(
    kind: int,
    tvec: tuple[int, int],
    direction: int,
    dab: tuple[int, int],
    start: np.ndarray,
    t: np.ndarray,
    options: LatticeOptions,
    fopts: FootprintOptions,
) -> np.ndarray:
    cfg = np.repeat(start[None, :], t.size, axis=0)
    dth = options.heading_step
    if kind == TRANSLATE:
        cfg[:, 0] += t * tvec[0] * options.resolution
        cfg[:, 1] += t * tvec[1] * options.resolution
    elif kind in (ROTATE_R1, ROTATE_OBJECT, ROTATE_R2):
        poses = system_poses(start, fopts)
        centre = {ROTATE_R1: poses.robot1, ROTATE_OBJECT: poses.table, ROTATE_R2: poses.robot2}[kind]
        alpha = direction * dth * t
        rx, ry = start[0] - centre[0], start[1] - centre[1]
        c, s = np.cos(alpha), np.sin(alpha)
        cfg[:, 0] = centre[0] + c * rx - s * ry
        cfg[:, 1] = centre[1] + s * rx + c * ry
        cfg[:, 2] += alpha
    elif kind == PIVOT:
        cfg[:, 3] += t * dab[0] * dth
        cfg[:, 4] += t * dab[1] * dth
    return cfg


def _heading_vectors(
    options: LatticeOptions, length_cells: float, lo: float, hi: float
) -> list[tuple[int, int]]:
    """Integer vectors closest in direction to each heading, of length in [lo, hi] * length."""
    k_count = options.num_headings
    quarter = k_count // 4
    base = []
    span = int(math.ceil(hi * length_cells)) + 1
    for k in range(quarter):
        ang = k * options.heading_step
        best = None
        for i in range(-span, span + 1):
            for j in range(-span, span + 1):
                n = math.hypot(i, j)
                if n == 0 or n < lo * length_cells - 1e-9 or n > hi * length_cells + 1e-9:
                    continue
                err = abs(math.atan2(math.sin(math.atan2(j, i) - ang), math.cos(math.atan2(j, i) - ang)))
                score = (round(err, 9), round(abs(n - length_cells), 9), i, j)
                if best is None or score < best[0]:
                    best = (score, (i, j))
        assert best is not None
        base.append(best[1])
    out = [(0, 0)] * k_count
    for k in range(k_count):
        i, j = base[k % quarter]
        for _ in range(k // quarter):
            i, j = -j, i
        out[k] = (i, j)
    return out


def _base_specs(
    options: LatticeOptions, k: int, long_v: list[tuple[int, int]], short_v: list[tuple[int, int]]
) -> list[_Spec]:
    df = options.difficulty
    kk = options.num_headings
    q = kk // 4
    specs = [
        _Spec("forward", TRANSLATE, long_v[k], df=df.forward),
        _Spec("backward", TRANSLATE, long_v[(k + 2 * q) % kk], df=df.backward),
        _Spec("sideways_left", TRANSLATE, long_v[(k + q) % kk], df=df.sideways),
        _Spec("sideways_right", TRANSLATE, long_v[(k - q) % kk], df=df.sideways),
    ]
    if options.diagonals:
        e = kk // 8
        specs += [
            _Spec("diagonal_forward_left", TRANSLATE, long_v[(k + e) % kk], df=df.diagonal),
            _Spec("diagonal_forward_right", TRANSLATE, long_v[(k - e) % kk], df=df.diagonal),
            _Spec("diagonal_backward_left", TRANSLATE, long_v[(k + 3 * e) % kk], df=df.backward_diagonal),
            _Spec("diagonal_backward_right", TRANSLATE, long_v[(k - 3 * e) % kk], df=df.backward_diagonal),
        ]
    if options.short_steps:
        specs += [
            _Spec("forward_short", TRANSLATE, short_v[k], df=df.forward),
            _Spec("backward_short", TRANSLATE, short_v[(k + 2 * q) % kk], df=df.backward),
        ]
    for name, kind in (("rotate_r1", ROTATE_R1), ("rotate_object", ROTATE_OBJECT), ("rotate_r2", ROTATE_R2)):
        specs += [
            _Spec(f"{name}_ccw", kind, direction=1, df=df.turn_in_place),
            _Spec(f"{name}_cw", kind, direction=-1, df=df.turn_in_place),
        ]
    if options.pivots:
        for name, da, db in (
            ("pivot_object_ccw", 1, 0),
            ("pivot_object_cw", -1, 0),
            ("pivot_r2_ccw", 0, 1),
            ("pivot_r2_cw", 0, -1),
            ("c_turn_ccw", 1, 1),
            ("c_turn_cw", -1, -1),
            ("s_turn_ccw", 1, -1),
            ("s_turn_cw", -1, 1),
        ):
            specs.append(_Spec(name, PIVOT, da=da, db=db, df=df.pivot))
    return specs


def _rot90(v: np.ndarray, times: int) -> np.ndarray:
    v = np.array(v, copy=True)
    for _ in range(times % 4):
        v = np.stack([-v[..., 1], v[..., 0]], axis=-1)
    return v


def _cell_keys(cells: np.ndarray) -> np.ndarray:
    return cells[:, 1].astype(np.int64) * 1_000_003 + cells[:, 0].astype(np.int64)


def _primitive_cost(
    spec: _Spec, start: np.ndarray, end: np.ndarray, options: LatticeOptions, fopts: FootprintOptions
) -> float:
    """Eq. 3 as restored in NOTES.md, difficulty factor included [s]."""
    p0 = system_poses(start, fopts)
    p1 = system_poses(end, fopts)
    d1 = float(np.hypot(*(p1.robot1[:2] - p0.robot1[:2])))
    if d1 > 1e-9:
        return d1 / options.v1_max * spec.df
    d2 = float(np.hypot(*(p1.robot2[:2] - p0.robot2[:2])))
    if d2 > 1e-9:
        return d2 / options.v2_max * spec.df
    # Neither pelvis moves: pay the larger pivot travel at the slower robot's speed.
    dp = max(float(np.hypot(*(p1.pivot1 - p0.pivot1))), float(np.hypot(*(p1.pivot2 - p0.pivot2))))
    if dp <= 1e-9:
        raise InvalidOptions(f"primitive {spec.label} does not move the system")
    return dp / min(options.v1_max, options.v2_max) * spec.df


@functools.lru_cache(maxsize=8)
def build_primitive_table(  # long: one table, primitive family by family
    options: LatticeOptions,
    footprint: FootprintOptions,
) -> PrimitiveTable:
    """Precompute the primitives of a lattice (cached per pair of options).

    Args:
        options: lattice options.
        footprint: footprint options.

    Returns:
        The primitive table.
    """
    res = options.resolution
    kk = options.num_headings
    quarter = kk // 4
    nj = options.joint_limit_steps
    ncomb = options.num_joint_combos
    dth = options.heading_step
    long_v = _heading_vectors(options, options.step_length / res, 0.75, 1.5)
    short_v = _heading_vectors(options, 1.0, 1.0, 2.3)
    labels: list[str] = []
    # Per base combo (k < quarter): lists of per-primitive records.
    base: dict[int, list[dict]] = {}
    base_fp: dict[int, np.ndarray] = {}
    for k in range(quarter):
        for ab in range(ncomb):
            a, b = options.joint_pair(ab)
            start = np.array([0.0, 0.0, k * dth, a * dth, b * dth])
            base_fp[k * ncomb + ab] = raster_rectangles(
                footprint_rectangles(start, footprint).reshape(-1, 5), res
            )

    def static_fp(k: int, ab: int) -> np.ndarray:
        return _rot90(base_fp[(k % quarter) * ncomb + ab], k // quarter)

    for k in range(quarter):
        specs = _base_specs(options, k, long_v, short_v)
        for ab in range(ncomb):
            a, b = options.joint_pair(ab)
            start = np.array([0.0, 0.0, k * dth, a * dth, b * dth])
            fp_keys = _cell_keys(base_fp[k * ncomb + ab])
            records = []
            for spec in specs:
                na, nb = a + spec.da, b + spec.db
                if abs(na) > nj or abs(nb) > nj:
                    continue
                end_exact = _exact_motion(
                    spec.kind,
                    spec.tvec,
                    spec.direction,
                    (spec.da, spec.db),
                    start,
                    np.array([1.0]),
                    options,
                    footprint,
                )[0]
                di = int(round(end_exact[0] / res))
                dj = int(round(end_exact[1] / res))
                residual = np.array([di * res - end_exact[0], dj * res - end_exact[1]])
                if spec.kind == TRANSLATE:
                    travel = math.hypot(*spec.tvec) * res
                else:
                    travel = dth * 2.5
                travel += float(np.hypot(*residual))
                n = max(2, int(math.ceil(travel / (0.4 * res))) + 1)
                t = np.linspace(0.0, 1.0, n)
                cfg = _exact_motion(
                    spec.kind, spec.tvec, spec.direction, (spec.da, spec.db), start, t, options, footprint
                )
                cfg[:, 0:2] += t[:, None] * residual[None, :]
                nk = (k + (spec.direction if spec.kind in (ROTATE_R1, ROTATE_OBJECT, ROTATE_R2) else 0)) % kk
                nab = options.joint_combo(na, nb)
                # Grow the rectangles by half the largest travel between samples, so that the
                # sampled union covers the continuous sweep.
                rects = footprint_rectangles(cfg, footprint).reshape(-1, 5).copy()
                rects[:, 3:5] += 0.5 * travel / (n - 1)
                cells = raster_rectangles(rects, res)
                # The end state's own footprint is part of the sweep, exactly as the table stores it,
                # so every reached state has a collision-free footprint by construction.
                cells = np.concatenate([cells, static_fp(nk, nab) + np.array([di, dj])])
                cells = np.unique(cells[~np.isin(_cell_keys(cells), fp_keys)], axis=0)
                extra = cells
                end = cfg[-1].copy()
                end[0], end[1] = di * res, dj * res
                if spec.label not in labels:
                    labels.append(spec.label)
                records.append(
                    dict(
                        di=di,
                        dj=dj,
                        nk=nk,
                        nab=nab,
                        cost=_primitive_cost(spec, start, end, options, footprint),
                        label=labels.index(spec.label),
                        kind=spec.kind,
                        tvec=spec.tvec,
                        direction=spec.direction,
                        dab=(spec.da, spec.db),
                        residual=residual,
                        extra=extra,
                    )
                )
            base[k * ncomb + ab] = records
    cols: dict[str, list] = {
        name: []
        for name in ("di", "dj", "nk", "nab", "cost", "label", "kind", "tvec", "direction", "dab", "residual")
    }
    comb_ptr = [0]
    swept_parts: list[np.ndarray] = []
    swept_ptr = [0]
    fp_parts: list[np.ndarray] = []
    fp_ptr = [0]
    for k in range(kk):
        rot = k // quarter
        kb = k % quarter
        for ab in range(ncomb):
            fp = _rot90(base_fp[kb * ncomb + ab], rot)
            fp_parts.append(fp)
            fp_ptr.append(fp_ptr[-1] + len(fp))
            for rec in base[kb * ncomb + ab]:
                dij = _rot90(np.array([rec["di"], rec["dj"]]), rot)
                cols["di"].append(int(dij[0]))
                cols["dj"].append(int(dij[1]))
                cols["nk"].append((rec["nk"] + rot * quarter) % kk)
                cols["nab"].append(rec["nab"])
                cols["cost"].append(rec["cost"])
                cols["label"].append(rec["label"])
                cols["kind"].append(rec["kind"])
                cols["tvec"].append(tuple(_rot90(np.array(rec["tvec"]), rot)))
                cols["direction"].append(rec["direction"])
                cols["dab"].append(rec["dab"])
                cols["residual"].append(_rot90(rec["residual"], rot))
                extra = _rot90(rec["extra"], rot)
                swept_parts.append(extra)
                swept_ptr.append(swept_ptr[-1] + len(extra))
            comb_ptr.append(comb_ptr[-1] + len(base[kb * ncomb + ab]))

    def arr(name: str, dtype: type) -> np.ndarray:
        out = np.asarray(cols[name], dtype=dtype)
        out.setflags(write=False)
        return out

    def ro(x: np.ndarray) -> np.ndarray:
        x.setflags(write=False)
        return x

    slots = np.diff(np.asarray(comb_ptr))
    return PrimitiveTable(
        options=options,
        footprint=footprint,
        labels=tuple(labels),
        max_slots=int(slots.max()),
        comb_ptr=ro(np.asarray(comb_ptr, dtype=np.int64)),
        di=arr("di", np.int64),
        dj=arr("dj", np.int64),
        nk=arr("nk", np.int64),
        nab=arr("nab", np.int64),
        cost=arr("cost", np.float64),
        label=arr("label", np.int64),
        kind=arr("kind", np.int64),
        tvec=arr("tvec", np.int64).reshape(-1, 2),
        direction=arr("direction", np.int64),
        dab=arr("dab", np.int64).reshape(-1, 2),
        residual=ro(np.asarray(cols["residual"], dtype=np.float64).reshape(-1, 2)),
        swept_ptr=ro(np.asarray(swept_ptr, dtype=np.int64)),
        swept=ro(np.concatenate(swept_parts).astype(np.int64).reshape(-1, 2)),
        fp_ptr=ro(np.asarray(fp_ptr, dtype=np.int64)),
        fp=ro(np.concatenate(fp_parts).astype(np.int64).reshape(-1, 2)),
    )
