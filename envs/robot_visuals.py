"""Visual-only geometry of the Nao: tape strips, printed details, camera housing, limb meshes.

The marks (black tape strips as the paper's, dark and light patches like the real shell's printed
details, the RGB-D camera's housing) give the other robot's visual feedback corners to track; they
are thin boxes merged into one mesh per link and colour (``link_marks``). Limbs and feet are drawn
through meshes of their collision capsules and boxes (``body_mesh``), as MuJoCo would draw them.
``envs.robot_mjcf`` writes all of them into the MJCF.
"""

from __future__ import annotations

import functools
import math
import re
from dataclasses import dataclass

import numpy as np

from envs.robot_description import CAMERA_POS_IN_HEAD, load_description

# Black strips (visual only) on the front of the torso, the head and the thighs: six per robot, as
# the paper's tape, so that corner features exist on the robot the other one tracks. Like real tape
# they are not quite square to the body: a slanted edge keeps its sub-pixel position in the aliased
# rendering (its pixel steps move), an edge along the pixel rows or columns jumps a whole pixel.
_STRIPS: dict[str, list[str]] = {
    "torso": [
        'type="box" size="0.002 0.05 0.006" pos="0.038 0 0.08" euler="0.12 0 0"',
        'type="box" size="0.002 0.006 0.045" pos="0.038 0.025 0.02" euler="-0.15 0 0"',
        'type="box" size="0.002 0.05 0.006" pos="0.038 0 -0.03" euler="-0.1 0 0"',
        'type="box" size="0.002 0.006 0.03" pos="0.038 -0.03 0.03" euler="0.6 0 0"',
    ],
    "Head": ['type="box" size="0.006 0.04 0.005" pos="0.058 0 0.06" euler="0.12 0 0"'],
    "LThigh": ['type="box" size="0.004 0.02 0.005" pos="0.03 0 -0.05" euler="0.15 0 0"'],
    "RThigh": ['type="box" size="0.004 0.02 0.005" pos="0.03 0 -0.05" euler="-0.15 0 0"'],
}


# Printed details (visual only): the real Nao's shell carries logos, joint covers, eye and ear rings
# and seams; here they are dark and light patches, scattered without overlap (seeded, so the model is
# deterministic) over the faces the other robot's camera sees, so that the visual feedback finds
# GFTT corners on more of the robot than the six strips. Each patch is a thin box tangent to its
# surface, in the ``nao_strip`` class (no contact, no mass; the links' inertials are explicit).
_DETAIL_SEED = 2016
TORSO_HALF = (0.005, 0.008)
TORSO_GAP = 0.006
HEAD_HALF = (0.007, 0.01)
HEAD_GAP = 0.012
_DETAIL_COLOURS = ("0.02 0.02 0.02 1", "0.02 0.02 0.02 1", "0.3 0.32 0.36 1")


def _parse_strip(attrs: str) -> tuple[np.ndarray, np.ndarray, float]:
    """(size, pos, euler x angle) of a strip's attribute string."""
    fields = dict(re.findall(r'(\w+)="([^"]*)"', attrs))
    size = np.array(fields["size"].split(), dtype=float)
    pos = np.array(fields["pos"].split(), dtype=float)
    angle = float(fields.get("euler", "0 0 0").split()[0])
    return size, pos, angle


MARK_BLACK = "0.02 0.02 0.02 1"
"""Colour of the tape strips, the camera and the dark printed details (``nao_strip`` class)."""


@dataclass(frozen=True)
class MarkBox:
    """One visual-only box on a link: a tape strip, a printed detail or the camera housing.

    Attributes:
        centre: centre in the link frame [m].
        rot: (3, 3) rotation whose columns are the box's axes in the link frame.
        half: half extents along the box's axes [m].
        rgba: colour, as MJCF ``rgba`` text.
    """

    centre: tuple[float, float, float]
    rot: tuple[tuple[float, float, float], ...]
    half: tuple[float, float, float]
    rgba: str

    @classmethod
    def tangent(
        cls, centre: np.ndarray, x: np.ndarray, y: np.ndarray, half: tuple[float, ...], rgba: str
    ) -> MarkBox:
        """A thin box centred at ``centre`` with its faces along ``x`` and ``y``.

        The numbers are rounded as MJCF text of ``pos``/``xyaxes``/``size`` was (6 decimals for
        the position and the axes, 5 for the sizes) and the axes are orthonormalised as MuJoCo
        orthonormalises ``xyaxes``.
        """
        ax = np.round(np.asarray(x, dtype=float), 6)
        ay = np.round(np.asarray(y, dtype=float), 6)
        ax = ax / np.linalg.norm(ax)
        ay = ay - (ay @ ax) * ax
        ay = ay / np.linalg.norm(ay)
        rot = np.column_stack([ax, ay, np.cross(ax, ay)])
        return cls(
            centre=tuple(float(v) for v in np.round(centre, 6)),
            rot=tuple(tuple(float(v) for v in row) for row in rot),
            half=tuple(round(float(h), 5) for h in half),
            rgba=rgba,
        )

    @classmethod
    def strip(cls, attrs: str, rgba: str = MARK_BLACK) -> MarkBox:
        """A box from a ``_STRIPS`` attribute string (``size``, ``pos``, ``euler`` about x)."""
        size, pos, angle = _parse_strip(attrs)
        c, s = math.cos(angle), math.sin(angle)
        rot = ((1.0, 0.0, 0.0), (0.0, c, -s), (0.0, s, c))
        return cls(tuple(float(v) for v in pos), rot, tuple(float(v) for v in size), rgba)


def box_mesh(boxes: tuple[MarkBox, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Triangles of several boxes in one mesh: 4 vertices with the face's normal per face.

    Returns:
        ``(vertices (24 n, 3) [m], normals (24 n, 3), faces (12 n, 3) vertex indices)``, each
        face wound counter-clockwise seen from outside.
    """
    verts, normals, faces = [], [], []
    for box in boxes:
        rot, centre, half = np.array(box.rot), np.array(box.centre), np.array(box.half)
        for axis in range(3):
            for sign in (-1.0, 1.0):
                n = np.zeros(3)
                n[axis] = sign
                u = np.zeros(3)
                u[(axis + 1) % 3] = 1.0
                v = np.cross(n, u)  # (u, v, n) right-handed: counter-clockwise about n
                base = len(verts)
                for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                    local = (n + a * u + b * v) * half
                    verts.append(centre + rot @ local)
                    normals.append(rot @ n)
                faces += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return np.array(verts), np.array(normals), np.array(faces, dtype=int)


BODY_SLICES = 12
"""Slices around a limb's visual capsule mesh (the scene's ``<quality numslices>``)."""
BODY_CAP_RINGS = 4
"""Latitude rings of each half sphere of a limb's visual capsule (``numstacks / 2`` of MuJoCo's)."""


def _z_to(v: np.ndarray) -> np.ndarray:
    """Rotation matrix turning +z onto the unit vector ``v`` the shortest way (MuJoCo's fromto)."""
    axis = np.cross([0.0, 0.0, 1.0], v)
    sin, cos = float(np.linalg.norm(axis)), float(v[2])
    if sin < 1e-10:
        return np.eye(3) if cos > 0 else np.diag([1.0, -1.0, -1.0])
    k = axis / sin
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + sin * kx + (1.0 - cos) * (kx @ kx)


def _capsule_mesh(p0: np.ndarray, p1: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A capsule from ``p0`` to ``p1`` as MuJoCo draws it, without the cylinder's stacks.

    The same ``BODY_SLICES`` slices (at the same azimuths about the axis) and ``BODY_CAP_RINGS``
    rings per half sphere as the built-in capsule, so the outline is the same; the straight
    cylinder is one band of quads instead of ``numstacks`` (MuJoCo subdivides it along its
    length only for per-vertex lighting, which along a straight side barely changes).

    Returns:
        ``(vertices (n, 3) [m], normals (n, 3), faces (m, 3))``, wound counter-clockwise seen
        from outside.
    """
    axis = p1 - p0
    half = 0.5 * float(np.linalg.norm(axis))
    rot, centre = _z_to(axis / (2.0 * half)), 0.5 * (p0 + p1)
    # rings from the bottom pole up: (elevation [rad], z offset of the sphere centre [m])
    rings = [(-0.5 * math.pi * i / BODY_CAP_RINGS, -half) for i in range(BODY_CAP_RINGS - 1, 0, -1)]
    rings += [(0.0, -half), (0.0, half)]
    rings += [(0.5 * math.pi * i / BODY_CAP_RINGS, half) for i in range(1, BODY_CAP_RINGS)]
    az = 2.0 * math.pi * np.arange(BODY_SLICES) / BODY_SLICES
    normals = [np.array([0.0, 0.0, -1.0])]
    points = [np.array([0.0, 0.0, -half - radius])]
    for el, z in rings:
        for a in az:
            n = np.array([math.cos(a) * math.cos(el), math.sin(a) * math.cos(el), math.sin(el)])
            normals.append(n)
            points.append(radius * n + [0.0, 0.0, z])
    normals.append(np.array([0.0, 0.0, 1.0]))
    points.append(np.array([0.0, 0.0, half + radius]))
    top, n = len(points) - 1, BODY_SLICES
    faces = [(0, 1 + (j + 1) % n, 1 + j) for j in range(n)]
    for i in range(len(rings) - 1):
        lo, hi = 1 + i * n, 1 + (i + 1) * n
        for j in range(n):
            k = (j + 1) % n
            faces += [(lo + j, lo + k, hi + k), (lo + j, hi + k, hi + j)]
    last = 1 + (len(rings) - 1) * n
    faces += [(last + j, last + (j + 1) % n, top) for j in range(n)]
    verts = np.array(points) @ rot.T + centre
    return verts, np.array(normals) @ rot.T, np.array(faces, dtype=int)


def body_mesh(kind: str, attrs: str) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The visual mesh of a limb (capsule) or a foot (box) of ``envs.robot_mjcf._link_geoms``, else None.

    The torso box and the head sphere are drawn as they are: the torso's face is large in the
    other robot's view and MuJoCo's subdivided box lights it closer to per-pixel lighting.
    """
    fields = dict(re.findall(r'(\w+)="([^"]*)"', attrs))
    size = np.array(fields["size"].split(), dtype=float)
    if fields["type"] == "capsule":
        ends = np.array(fields["fromto"].split(), dtype=float)
        return _capsule_mesh(ends[:3], ends[3:], float(size[0]))
    if kind == "foot":
        pos = np.array(fields.get("pos", "0 0 0").split(), dtype=float)
        box = MarkBox(tuple(pos), ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)), tuple(size), "")
        return box_mesh((box,))
    return None


def _rects_overlap(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    """Whether two oriented rectangles ``(cu, cv, hu, hv, angle)`` overlap (separating axes)."""
    axes = []
    corners = []
    for cu, cv, hu, hv, ang in (a, b):
        e1 = (math.cos(ang), math.sin(ang))
        e2 = (-e1[1], e1[0])
        axes += [e1, e2]
        corners.append([(cu + su * hu * e1[0] + sv * hv * e2[0], cv + su * hu * e1[1] + sv * hv * e2[1])
                        for su in (-1, 1) for sv in (-1, 1)])  # fmt: skip
    for x, y in axes:
        pa = [p[0] * x + p[1] * y for p in corners[0]]
        pb = [p[0] * x + p[1] * y for p in corners[1]]
        if max(pa) < min(pb) or max(pb) < min(pa):
            return False
    return True


def _may_overlap(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    """False only when two rectangles' circumscribed circles lie apart (then they cannot overlap).

    A cheap first test in front of :func:`_rects_overlap`; the 1 mm slack leaves every near case
    to the exact test, so the patches placed do not change.
    """
    reach = math.hypot(a[2], a[3]) + math.hypot(b[2], b[3]) + 1e-3
    return (a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 <= reach * reach


def _scatter_patches(
    rng: np.random.Generator,
    u_range: tuple[float, float],
    v_range: tuple[float, float],
    keep_out: list[tuple[float, ...]],
    half_range: tuple[float, float],
    gap: float,
    tries: int = 4000,
) -> list[tuple[float, ...]]:
    """Rectangles ``(cu, cv, hu, hv, angle)`` scattered in a face chart without overlap.

    Each is ``gap`` [m] from the others and from ``keep_out`` and turned by a random angle: a
    slanted edge keeps its sub-pixel position in an aliased rendering (its steps move), an edge
    along the pixel grid does not.
    """
    placed: list[tuple[float, ...]] = []
    for _ in range(tries):
        hu, hv = rng.uniform(*half_range, size=2)
        angle = rng.uniform(0.15, 0.5 * math.pi - 0.15)
        reach = math.hypot(hu, hv)
        cu = rng.uniform(u_range[0] + reach, u_range[1] - reach)
        cv = rng.uniform(v_range[0] + reach, v_range[1] - reach)
        grown = (cu, cv, hu + gap, hv + gap, angle)
        if any(_may_overlap(grown, r) and _rects_overlap(grown, r) for r in keep_out + placed):
            continue
        placed.append((cu, cv, hu, hv, angle))
    return placed


@functools.lru_cache(maxsize=1)
def _printed_details() -> dict[str, tuple[MarkBox, ...]]:
    """Visual-only patches (thin boxes) per link, generated once.

    The torso front, the face and the forearms carry patches; the upper arms do not: they swing
    with the shoulders as the arms follow the load and lie along the robot's outline, and their
    patches made the visual feedback worse, in the static tests and during a walk alike.
    """
    out: dict[str, list[MarkBox]] = {}

    def face(link: str, k: int, u_range, v_range, keep, half, gap, place) -> None:
        rng = np.random.default_rng([_DETAIL_SEED, k])  # one stream per face: faces independent
        for patch in _scatter_patches(rng, u_range, v_range, keep, half, gap):
            centre, e_u, e_v, depth = place(patch)
            _, _, hu, hv, angle = patch
            x = math.cos(angle) * e_u + math.sin(angle) * e_v
            y = -math.sin(angle) * e_u + math.cos(angle) * e_v
            rgba = _DETAIL_COLOURS[int(rng.integers(len(_DETAIL_COLOURS)))]
            out.setdefault(link, []).append(MarkBox.tangent(centre, x, y, (hu, hv, depth), rgba))

    ey, ez = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])
    # torso front (x = 0.037; chart u = y, v = z), around the four torso strips
    keep = []
    for attrs in _STRIPS["torso"]:
        size, pos, angle = _parse_strip(attrs)
        keep.append((pos[1], pos[2], size[1], size[2], angle))
    face(
        "torso", 0, (-0.05, 0.05), (-0.06, 0.11), keep, TORSO_HALF, TORSO_GAP,
        lambda p: (np.array([0.0385, p[0], p[1]]), ey, ez, 0.0015),
    )  # fmt: skip
    # head sphere (centre z = 0.055, r = 0.062; chart u = r az, v = r el), around its strip
    r, hc = 0.062, np.array([0.0, 0.0, 0.055])

    def on_head(p: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        az, el = p[0] / r, p[1] / r
        n = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        e_u = np.array([-math.sin(az), math.cos(az), 0.0])
        sag = max(p[2], p[3]) ** 2 / (2 * r)
        return hc + (r + 0.0005) * n, e_u, np.cross(n, e_u), 0.001 + sag

    keep = [(0.0, 0.005, 0.043, 0.006, 0.12)]
    face("Head", 1, (-0.055, 0.055), (-0.045, 0.05), keep, HEAD_HALF, HEAD_GAP, on_head)
    # forearms (capsules along the link x axis; chart u = x, v = r phi)
    radius = 0.022
    x1 = {j["name"]: j["xyz"] for j in load_description()["joints"]}["LWristYaw"][0]
    ex = np.array([1.0, 0.0, 0.0])

    def on_forearm(p: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        phi = p[1] / radius
        n = np.array([0.0, math.cos(phi), math.sin(phi)])
        sag = max(p[2], p[3]) ** 2 / (2 * radius)
        return ex * p[0] + (radius + 0.0005) * n, ex, np.cross(n, ex), 0.001 + sag

    span = (-math.pi * radius, math.pi * radius)
    for k, side in enumerate("LR"):
        face(f"{side}ForeArm", 2 + k, (0.0, x1), span, [], (0.007, 0.01), 0.012, on_forearm)
    return {k: tuple(v) for k, v in out.items()}


XTION = MarkBox(
    centre=(round(CAMERA_POS_IN_HEAD[0] - 0.02, 4), 0.0, round(CAMERA_POS_IN_HEAD[2] - 0.005, 4)),
    rot=((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
    half=(0.018, 0.09, 0.015),
    rgba=MARK_BLACK,
)
"""The RGB-D camera's housing on top of the head (``Head`` link frame)."""


@functools.lru_cache(maxsize=4)
def link_marks(
    marking_strips: bool = True, printed_details: bool = True
) -> dict[str, tuple[tuple[str, tuple[MarkBox, ...]], ...]]:
    """The visual-only boxes of every link, grouped by colour (black first).

    Each group is drawn as one mesh geom (``robot_assets_xml``): the renderer's cost grows with
    the number of geoms and their vertices, not with what a mesh holds, and a box drawn as a mesh
    has 12 triangles where MuJoCo's built-in box has ``numquads`` squared times more. The boxes
    and their colours are the ones the strips, details and camera housing always had.

    Args:
        marking_strips: include the tape strips (``NaoModelOptions.marking_strips``).
        printed_details: include the printed details (``NaoModelOptions.printed_details``).

    Returns:
        Per link name, ``(rgba, boxes)`` pairs.
    """
    per_link: dict[str, list[MarkBox]] = {}
    if marking_strips:
        for link, strips in _STRIPS.items():
            per_link.setdefault(link, []).extend(MarkBox.strip(a) for a in strips)
    if printed_details:
        for link, boxes in _printed_details().items():
            per_link.setdefault(link, []).extend(boxes)
    per_link.setdefault("Head", []).append(XTION)
    out = {}
    for link, boxes in per_link.items():
        colours = sorted({b.rgba for b in boxes}, key=lambda c: (c != MARK_BLACK, c))
        out[link] = tuple((c, tuple(b for b in boxes if b.rgba == c)) for c in colours)
    return out
