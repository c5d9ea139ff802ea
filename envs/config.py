"""Options of the ``cotransport_v1`` environment: code defaults, YAML overrides, strict keys.

Every option has a default here. ``configs/env/*.yaml`` files override them (nested mappings for
``reward``, ``faults`` and ``robot``); an unknown key anywhere fails with the list of valid keys.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from envs.errors import ConfigError
from envs.options_io import as_tuples, from_mapping
from envs.robot_description import NaoModelOptions


def _from_mapping(base: Any, values: Any, where: str) -> Any:
    """Options ``base`` (a class or an instance) with a nested mapping applied (:mod:`envs.options_io`)."""
    return from_mapping(base, values, where, ConfigError)


def _positive(owner: str, name: str, value: Any) -> None:
    if (
        isinstance(value, bool)
        or not isinstance(value, int | float)
        or not math.isfinite(value)
        or value <= 0
    ):
        raise ConfigError(f"{owner}.{name} must be a positive number, got {value!r}")


def _non_negative(owner: str, name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or value < 0:
        raise ConfigError(f"{owner}.{name} must be a number >= 0, got {value!r}")


@dataclass(frozen=True)
class RewardScales:
    """Scales of the named terms of the shared cooperative reward (all terms are summed).

    Attributes:
        progress: per metre the table centre moved toward the goal during the step [1/m].
        sync: per metre of the pair's planar relative-pose error, every step [1/m].
        tilt: per radian of table tilt, every step [1/rad].
        collision: per step with a robot or the table touching an obstacle or a wall [-].
        fall: once, on the step a robot falls [-].
        effort: per squared servo torque, summed over both robots' servos [1/(N m)^2].
    """

    progress: float = 10.0
    sync: float = 0.1
    tilt: float = 0.1
    collision: float = 1.0
    fall: float = 10.0
    effort: float = 1e-4

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            _non_negative("RewardScales", f.name, getattr(self, f.name))


Range = tuple[float, float]
"""A ``(low, high)`` interval that a randomised value is drawn from, uniformly, at every reset."""


def is_range(value: Any) -> bool:
    """Whether ``value`` is a ``(low, high)`` range of numbers rather than one number."""
    return (
        isinstance(value, tuple)
        and len(value) == 2
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    )


def bounds(value: Any) -> tuple[float, float]:
    """The ``(low, high)`` bounds of a number (both itself) or of a range."""
    return (float(value[0]), float(value[1])) if is_range(value) else (value, value)


def _check_range(owner: str, name: str, value: Any, minimum: float, strict: bool = False) -> None:
    """A number or a ``(low, high)`` range whose ends are finite and at least ``minimum``."""
    lo, hi = bounds(value)
    for v in (lo, hi):
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ConfigError(f"{owner}.{name} must be a number or a (low, high) range, got {value!r}")
        if v < minimum or (strict and v <= minimum):
            relation = ">" if strict else ">="
            raise ConfigError(f"{owner}.{name} must be {relation} {minimum:g}, got {value!r}")
    if lo > hi:
        raise ConfigError(f"{owner}.{name}: a range is (low, high) with low <= high, got {value!r}")


def _check_window(owner: str, name: str, entry: tuple, size: int, layout: str) -> None:
    """A ``(t_start, t_end, ...)`` entry: times >= 0 and every drawn start before every drawn end."""
    if not isinstance(entry, tuple) or len(entry) != size:
        raise ConfigError(f"{owner}.{name} entries are {layout}, got {entry!r}")
    _check_range(owner, name, entry[0], 0.0)
    _check_range(owner, name, entry[1], 0.0)
    if not bounds(entry[0])[1] < bounds(entry[1])[0]:
        raise ConfigError(f"{owner}.{name}: t_start must be before t_end (every draw of them), got {entry!r}")


@dataclass(frozen=True)
class FaultOptions:
    """Seeded, configurable faults.

    Any number below, a scalar or an element of an entry, may instead be a ``(low, high)`` range:
    the env draws it uniformly from the reset seed at every reset (``envs.randomisation``), so
    that training and evaluation can randomise the faults (``foot_slip: [[[3, 15], [20, 25],
    [0.05, 0.3]]]``: a slip starting in [3, 15] s, ending in [20, 25] s, friction in [0.05, 0.3]).

    Attributes:
        plain_floor: a plain room: floor, walls and obstacles without texture (visual odometry should
            fail in it, as on the paper's plain floor). Set when the env is built.
        camera_blackouts: ``(t_start, t_end)`` windows [s] in which both cameras deliver black
            frames with no depth.
        encoder_noise_std: Gaussian noise on the joint encoders [rad] (velocities get it / dt).
        foot_slip: ``(t_start, t_end, friction)`` windows [s, s, -] in which the feet's sliding
            friction drops to ``friction``.
        moved_obstacles: ``(index, time_s, x, y, yaw)`` entries: obstacle ``index`` of the map is
            moved to ``(x, y, yaw)`` from ``time_s`` on [-, s, m, m, rad] (added to the map's own).
        obstacle_speed: how fast a moved obstacle slides to its new pose [m/s] (a person pushing a
            box); 0 puts it there at once.
        obstacle_clearance: a sliding obstacle halts while its next position would come nearer
            than this to a robot's torso or the table [m]: a fault the pair can see coming, never
            an obstacle dropped onto it.
        image_noise_std: Gaussian noise on the RGB images [grey levels, 0-255].
        depth_noise_std: Gaussian depth noise at 1 m, growing with the square of the depth [m];
            on returns only (a pixel beyond ``depth_range`` stays without a return).
        depth_edge_dropout: probability that a pixel at a depth edge has no return (depth 0), as
            structured-light sensors lose returns at depth discontinuities [-].
        depth_edge_jump: a pixel is at a depth edge when a 4-neighbour's depth differs from its
            own by more than this fraction of it [-].
        motion_blur: blur the RGB images along the image's horizontal axis by the head's yaw rate
            times the exposure time.
        exposure: exposure time used for the motion blur [s].
        pushes: ``(t_start, duration, force)`` entries [s, s, N]: from ``t_start`` on, for
            ``duration``, a horizontal force of ``force`` pushes every robot's torso (at its centre
            of mass, ``xfrc_applied``), each robot in its own direction, drawn uniformly in
            [0, 2 pi) from the reset seed's generator: a person bumping into the pair.
    """

    plain_floor: bool = False
    camera_blackouts: tuple[tuple[Any, Any], ...] = ()
    encoder_noise_std: Any = 0.0
    foot_slip: tuple[tuple[Any, Any, Any], ...] = ()
    moved_obstacles: tuple[tuple[Any, Any, Any, Any, Any], ...] = ()
    obstacle_speed: float = 0.0
    obstacle_clearance: float = 0.3
    image_noise_std: Any = 0.0
    depth_noise_std: Any = 0.0
    depth_edge_dropout: Any = 0.0
    depth_edge_jump: float = 0.04
    motion_blur: bool = False
    exposure: float = 1.0 / 30.0
    pushes: tuple[tuple[Any, Any, Any], ...] = ()

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, as_tuples(getattr(self, f.name)))
        owner = "FaultOptions"
        for name in ("encoder_noise_std", "image_noise_std", "depth_noise_std", "depth_edge_dropout"):
            _check_range(owner, name, getattr(self, name), 0.0)
        if bounds(self.depth_edge_dropout)[1] > 1.0:
            raise ConfigError(
                f"{owner}.depth_edge_dropout is a probability in [0, 1], got {self.depth_edge_dropout!r}"
            )
        _non_negative(owner, "obstacle_speed", self.obstacle_speed)
        _non_negative(owner, "obstacle_clearance", self.obstacle_clearance)
        _positive(owner, "depth_edge_jump", self.depth_edge_jump)
        _positive(owner, "exposure", self.exposure)
        for w in self.camera_blackouts:
            _check_window(owner, "camera_blackouts", w, 2, "(t_start, t_end)")
        for w in self.foot_slip:
            _check_window(owner, "foot_slip", w, 3, "(t_start, t_end, friction > 0)")
            _check_range(owner, "foot_slip friction", w[2], 0.0, strict=True)
        for m in self.moved_obstacles:
            if not isinstance(m, tuple) or len(m) != 5 or is_range(m[0]) or int(m[0]) != m[0] or m[0] < 0:
                raise ConfigError(
                    f"{owner}.moved_obstacles entries are (index, time_s, x, y, yaw), got {m!r}"
                )
            _check_range(owner, "moved_obstacles time_s", m[1], 0.0)
            for v in m[2:]:
                _check_range(owner, "moved_obstacles pose", v, -math.inf)
        for p in self.pushes:
            if not isinstance(p, tuple) or len(p) != 3:
                raise ConfigError(
                    f"{owner}.pushes entries are (t_start, duration, force) [s, s, N], got {p!r}"
                )
            _check_range(owner, "pushes t_start", p[0], 0.0)
            _check_range(owner, "pushes duration", p[1], 0.0, strict=True)
            _check_range(owner, "pushes force", p[2], 0.0)

    @property
    def randomised(self) -> bool:
        """Whether any value is a range (drawn anew at every reset)."""
        scalars = [getattr(self, f.name) for f in dataclasses.fields(self)]
        entries = [
            v
            for group in (self.camera_blackouts, self.foot_slip, self.moved_obstacles, self.pushes)
            for e in group
            for v in e
        ]
        return any(is_range(v) for v in scalars + entries)


RENDER_MODES = ("rgb_array", "human")


@dataclass(frozen=True)
class CotransportOptions:
    """Options of ``cotransport_v1`` (see the env's manual for what each does).

    Attributes:
        map: a named map (``paper_1`` ... ``paper_5``), ``generated:SEED`` for a generated
            cluttered room, a YAML map path, or an ``envs.maps.MapSpec``.
        robots: 2 (the carrying pair, agents ``r1`` and ``r2``) or 1 (``r1`` alone, no table;
            the map's start and goal are then the robot's torso poses).
        table_mass: table mass [kg].
        timestep: physics step [s].
        substeps: physics steps per control tick; one ``step`` lasts ``timestep * substeps``.
        max_cycles: control ticks before truncation.
        cameras: render the head RGB-D cameras (off: no ``rgb``/``depth``/``frame_fresh``).
        camera_rate_hz: head camera frame rate [Hz].
        camera_width: head camera image width [px].
        camera_height: head camera image height [px].
        camera_latency_ticks: control ticks between a head-camera capture and the observation
            that delivers it (``frame_fresh`` = 1 there). 0: drawn synchronously, delivered at the
            tick of the capture. k >= 1: the state is snapshotted at the capture tick and drawn
            on a worker thread while the physics goes on, delivered k ticks (k x 10 ms) later;
            the frames are bit-identical to the synchronous ones, delayed (the frame at reset is
            always synchronous). At most one capture in flight: k x ``control_dt`` must be less
            than the frame period.
        camera_threads: worker threads that draw the head views, each with its own EGL context:
            0 draws them on the env's own thread, 1 on one worker, 2 one worker per robot's view
            (drawn side by side). ``None``: 0 when ``camera_latency_ticks`` is 0, else 1. Only
            the wall-clock time changes (frames are bit-identical); it shrinks only where a core
            is free.
        depth_range: ``(min, max)`` valid depth [m]; pixels outside read 0 (no return).
        gyro_noise_std: gyro noise [rad/s].
        accel_noise_std: accelerometer noise [m/s^2].
        angle_noise_std: noise of the IMU's roll/pitch estimate [rad].
        start_jitter: ``(dx, dy, dtheta)`` bounds of a uniform offset of the table-centre start
            pose, drawn from the reset seed (world frame) [m, m, rad]; None: the map's start.
        posture_jitter: bound of a uniform offset of every actuated joint's starting angle
            (servo target included), drawn from the reset seed [rad]; 0: the nominal posture.
        goal_tolerance: table-centre distance to the goal within which it may be delivered [m].
        goal_yaw_tolerance: table yaw error to the goal within which it may be delivered [rad].
        settle_time: the table is delivered once it has stayed within the goal tolerances, with
            both robots standing still, for this long [s] (set down in place, not passed by).
        settle_speed: a robot stands still while its torso's horizontal speed is under this
            [m/s] (a stepping Nao's torso moves at 0.05 m/s or more).
        settle_yaw_rate: ... and its torso's yaw rate is under this [rad/s].
        fall_height: torso height under which a robot has fallen [m].
        fall_tilt: torso tilt over which a robot has fallen [rad].
        grasp_break_distance: hand-to-handle weld gap that breaks the grasp [m].
        terminate_on_collision: end the episode when a robot or the table touches an obstacle.
        interpolate_targets: ramp the servo targets linearly across the substeps of a tick.
        render_width: width of ``render()`` images [px].
        render_height: height of ``render()`` images [px].
        reward: scales of the reward terms.
        faults: injected faults.
        robot: servo and contact parameters of the Naos.
    """

    map: Any = "paper_1"
    robots: int = 2
    table_mass: float = 0.4
    timestep: float = 0.002
    substeps: int = 5
    max_cycles: int = 15000
    cameras: bool = True
    camera_rate_hz: float = 15.0
    camera_width: int = 320
    camera_height: int = 240
    camera_latency_ticks: int = 0
    camera_threads: int | None = None
    depth_range: tuple[float, float] = (0.3, 4.0)
    gyro_noise_std: float = 0.0
    accel_noise_std: float = 0.0
    angle_noise_std: float = 0.0
    start_jitter: tuple[float, float, float] | None = None
    posture_jitter: float = 0.0
    goal_tolerance: float = 0.10
    goal_yaw_tolerance: float = 0.25
    settle_time: float = 2.0
    settle_speed: float = 0.02
    settle_yaw_rate: float = 0.1
    fall_height: float = 0.2
    fall_tilt: float = 0.7
    grasp_break_distance: float = 0.02
    terminate_on_collision: bool = True
    interpolate_targets: bool = True
    render_width: int = 640
    render_height: int = 480
    reward: RewardScales = field(default_factory=RewardScales)
    faults: FaultOptions = field(default_factory=FaultOptions)
    robot: NaoModelOptions = field(default_factory=NaoModelOptions)

    def __post_init__(self) -> None:
        if self.robots not in (1, 2):
            raise ConfigError(f"robots must be 1 or 2, got {self.robots!r}")
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, int) or self.substeps < 1:
            raise ConfigError(f"substeps must be an integer >= 1, got {self.substeps!r}")
        if isinstance(self.max_cycles, bool) or not isinstance(self.max_cycles, int) or self.max_cycles < 1:
            raise ConfigError(f"max_cycles must be an integer >= 1, got {self.max_cycles!r}")
        for name in ("table_mass", "timestep", "camera_rate_hz", "goal_tolerance", "goal_yaw_tolerance",
                     "fall_height", "fall_tilt", "grasp_break_distance", "settle_time", "settle_speed",
                     "settle_yaw_rate"):  # fmt: skip
            _positive("CotransportOptions", name, getattr(self, name))
        for name in ("gyro_noise_std", "accel_noise_std", "angle_noise_std", "posture_jitter"):
            _non_negative("CotransportOptions", name, getattr(self, name))
        if self.start_jitter is not None:
            jitter = as_tuples(self.start_jitter)
            if not isinstance(jitter, tuple) or len(jitter) != 3:
                raise ConfigError(
                    f"start_jitter must be None or (dx, dy, dtheta) [m, m, rad], got {jitter!r}"
                )
            for name, v in zip(("dx", "dy", "dtheta"), jitter, strict=True):
                _non_negative("CotransportOptions.start_jitter", name, v)
            object.__setattr__(self, "start_jitter", tuple(float(v) for v in jitter))
        for name in ("camera_width", "camera_height", "render_width", "render_height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not 16 <= value <= 1280:
                raise ConfigError(f"{name} must be an integer in [16, 1280] px, got {value!r}")
        lo, hi = self.depth_range
        if not 0 <= lo < hi:
            raise ConfigError(f"depth_range must be (min, max) with 0 <= min < max, got {self.depth_range}")
        control_dt = self.timestep * self.substeps
        if self.camera_rate_hz > 1.0 / control_dt + 1e-9:
            raise ConfigError(
                f"camera_rate_hz {self.camera_rate_hz} exceeds the control rate {1 / control_dt:.1f} Hz"
            )
        latency = self.camera_latency_ticks
        if isinstance(latency, bool) or not isinstance(latency, int) or latency < 0:
            raise ConfigError(f"camera_latency_ticks must be an integer >= 0, got {latency!r}")
        if latency * control_dt >= 1.0 / self.camera_rate_hz - 1e-9:
            raise ConfigError(
                f"camera_latency_ticks {latency} x {control_dt * 1e3:g} ms is not shorter than the "
                f"frame period {1e3 / self.camera_rate_hz:.1f} ms (one capture in flight at most)"
            )
        threads = self.camera_threads
        if threads is not None and (
            isinstance(threads, bool) or not isinstance(threads, int) or not 0 <= threads <= self.robots
        ):
            raise ConfigError(f"camera_threads must be None or an integer in [0, robots], got {threads!r}")
        if threads == 0 and latency > 0:
            raise ConfigError("camera_latency_ticks > 0 draws on a worker: camera_threads must be >= 1")

    @property
    def head_camera_threads(self) -> int:
        """The worker threads that draw the head views (``camera_threads`` resolved)."""
        if self.camera_threads is None:
            return 0 if self.camera_latency_ticks == 0 else 1
        return self.camera_threads

    @property
    def control_dt(self) -> float:
        """Duration of one control tick [s]."""
        return self.timestep * self.substeps

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> CotransportOptions:
        """Builds options from a (nested) mapping, rejecting unknown keys with the valid ones."""
        return _from_mapping(cls, values, "CotransportOptions")

    @classmethod
    def from_yaml(cls, path: str | Path, **overrides: Any) -> CotransportOptions:
        """Loads options from a YAML file, then applies keyword overrides.

        Args:
            path: YAML file with a mapping of options (``configs/env/*.yaml``).
            **overrides: options that replace the file's.

        Returns:
            The options.

        Raises:
            ConfigError: an unreadable file, or an unknown or invalid option.
        """
        try:
            values = yaml.safe_load(Path(path).read_text()) or {}
        except (OSError, yaml.YAMLError) as exc:
            raise ConfigError(f"cannot read env config {path}: {exc}") from exc
        if not isinstance(values, Mapping):
            raise ConfigError(f"env config {path} must hold a mapping of options")
        return cls.from_dict({**values, **overrides})


EPISODE_OPTIONS = (
    "start_jitter", "posture_jitter", "faults", "gyro_noise_std", "accel_noise_std", "angle_noise_std",
)  # fmt: skip
"""The options ``reset(options=...)`` may override for one episode (the rest shape the built env)."""


def with_episode_options(
    options: CotransportOptions, overrides: Mapping[str, Any] | None
) -> CotransportOptions:
    """The options of one episode: ``options`` with ``reset(options=...)``'s overrides applied.

    ``faults`` is merged over the env's own fault options (the keys given replace theirs).

    Args:
        options: the env's options.
        overrides: a mapping of ``EPISODE_OPTIONS`` keys, or None.

    Returns:
        The episode's options (``options`` itself when there is nothing to override).

    Raises:
        ConfigError: not a mapping, an unknown key, a bad value, or ``faults.plain_floor`` (the
            floor's texture is built with the env).
    """
    if overrides is None:
        return options
    if not isinstance(overrides, Mapping):
        raise ConfigError(f"reset options must be a mapping, got {type(overrides).__name__}")
    unknown = sorted(set(overrides) - set(EPISODE_OPTIONS))
    if unknown:
        raise ConfigError(
            f"unknown reset option(s) {unknown}; valid reset options: {sorted(EPISODE_OPTIONS)} "
            "(the others are set when the env is built)"
        )
    values = dict(overrides)
    if "faults" in values:
        faults = values["faults"]
        if not isinstance(faults, FaultOptions):
            if not isinstance(faults, Mapping):
                raise ConfigError(f"reset options.faults must be a mapping, got {type(faults).__name__}")
            faults = _from_mapping(options.faults, faults, "reset options.faults")
        if faults.plain_floor != options.faults.plain_floor:
            raise ConfigError(
                "reset options.faults.plain_floor: the floor's texture is set when the env is built"
            )
        values["faults"] = faults
    try:
        return dataclasses.replace(options, **values)
    except TypeError as exc:
        raise ConfigError(f"reset options: {exc}") from exc


