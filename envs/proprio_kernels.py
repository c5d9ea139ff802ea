"""The env's per-tick proprioception of every robot in one compiled (numba) call.

At this size (two robots, 72 numbers each) Python and NumPy call overhead, not arithmetic, set the
cost of a tick: ``proprio_kernel`` reads the encoders, the IMU and the FSRs, adds the noise, runs
the leg odometry (``envs.sensors.LegOdometry``, compiled, on the chains of
``envs.sensors.leg_chains``) and lays out the env's ``PROPRIO_SLICES``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_TWO_PI = 2.0 * math.pi

PROPRIO_WIDTH = 72
"""Length of one robot's proprioceptive vector (the env's ``PROPRIO_SLICES`` layout)."""
ODOMETRY_STATE = 7
"""Per robot: support foot (0 left, 1 right), the support foot's pose, the torso's pose."""


@njit(cache=True)
def _mul_quat(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    w = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    x = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    y = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    z = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]
    out[0], out[1], out[2], out[3] = w, x, y, z


@njit(cache=True)
def _rot_vec_quat(v: np.ndarray, q: np.ndarray, out: np.ndarray) -> None:
    """``out = R(q) v`` (MuJoCo's ``mju_rotVecQuat``)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    # t = 2 (q_vec x v); out = v + w t + q_vec x t
    tx = 2.0 * (y * v[2] - z * v[1])
    ty = 2.0 * (z * v[0] - x * v[2])
    tz = 2.0 * (x * v[1] - y * v[0])
    out[0] = v[0] + w * tx + (y * tz - z * ty)
    out[1] = v[1] + w * ty + (z * tx - x * tz)
    out[2] = v[2] + w * tz + (x * ty - y * tx)


@njit(cache=True)
def _torso_in_sole(
    joints: np.ndarray, links: np.ndarray, jidx: np.ndarray, length: int, sole: np.ndarray, out: np.ndarray
) -> None:
    """Planar pose of the torso in one sole's frame (``LegKinematics.torso_in_soles``, compiled)."""
    pos = np.zeros(3)
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    tmp = np.empty(3)
    qtmp = np.empty(4)
    qloc = np.empty(4)
    for k in range(length):
        link = links[k]
        # body frame: parent pos + R(parent) body_pos, parent quat * body_quat
        _rot_vec_quat(link[0:3], quat, tmp)
        pos += tmp
        _mul_quat(quat, link[3:7], qtmp)
        quat[:] = qtmp
        j = jidx[k]
        if j >= 0:  # a hinge about its axis through its anchor
            _rot_vec_quat(link[7:10], quat, tmp)
            anchor = pos + tmp
            half = 0.5 * (joints[j] - link[13])
            s = math.sin(half)
            qloc[0] = math.cos(half)
            qloc[1] = link[10] * s
            qloc[2] = link[11] * s
            qloc[3] = link[12] * s
            _mul_quat(quat, qloc, qtmp)
            quat[:] = qtmp
            _rot_vec_quat(link[7:10], quat, tmp)
            pos = anchor - tmp
        quat /= math.sqrt(quat[0] ** 2 + quat[1] ** 2 + quat[2] ** 2 + quat[3] ** 2)
    _rot_vec_quat(sole[0:3], quat, tmp)
    pos += tmp
    _mul_quat(quat, sole[3:7], qtmp)
    w, x, y, z = qtmp[0], qtmp[1], qtmp[2], qtmp[3]
    yaw = math.atan2(2.0 * (x * y + w * z), w * w + x * x - y * y - z * z)
    c, s = math.cos(yaw), math.sin(yaw)  # the inverse of the sole's planar pose
    out[0] = -c * pos[0] - s * pos[1]
    out[1] = s * pos[0] - c * pos[1]
    out[2] = (-yaw + math.pi) % _TWO_PI - math.pi


@njit(cache=True)
def _compose_into(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    c, s = math.cos(a[2]), math.sin(a[2])
    x = a[0] + c * b[0] - s * b[1]
    y = a[1] + s * b[0] + c * b[1]
    yaw = (a[2] + b[2] + math.pi) % _TWO_PI - math.pi
    out[0], out[1], out[2] = x, y, yaw


@njit(cache=True)
def _inverse_into(a: np.ndarray, out: np.ndarray) -> None:
    c, s = math.cos(a[2]), math.sin(a[2])
    x = -c * a[0] - s * a[1]
    y = s * a[0] - c * a[1]
    yaw = (-a[2] + math.pi) % _TWO_PI - math.pi
    out[0], out[1], out[2] = x, y, yaw


@njit(cache=True)
def _clip(x: float, lo: float, hi: float) -> float:
    # np.minimum(np.maximum(x, lo), hi), NaN passing through as NumPy's does
    if x < lo:
        x = lo
    if x > hi:
        x = hi
    return x


@njit(cache=True)
def proprio_kernel(  # long: one compiled (numba) loop
    qpos: np.ndarray,
    qvel: np.ndarray,
    sensordata: np.ndarray,
    qpos_idx: np.ndarray,
    qvel_idx: np.ndarray,
    sensor_adr: np.ndarray,
    noise: np.ndarray,
    noise_cols: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    goal: np.ndarray,
    full_cols: np.ndarray,
    links: np.ndarray,
    link_joints: np.ndarray,
    link_lengths: np.ndarray,
    soles: np.ndarray,
    odometry: np.ndarray,
    switch_ratio: float,
    reset: bool,
) -> np.ndarray:
    """Every robot's proprioceptive observation (``PROPRIO_WIDTH`` numbers each), as float32.

    What ``LegOdometry``/``LegKinematics`` and the env's layout (``PROPRIO_SLICES``) define,
    compiled: encoders, gyro, accelerometer, IMU roll/pitch, FSRs, noise, the encoder angles
    clipped to the joint limits driving the leg odometry, the goal, everything clipped.

    Args:
        qpos: ``data.qpos``.
        qvel: ``data.qvel``.
        sensordata: ``data.sensordata``.
        qpos_idx: (robots, 25) qpos addresses of the actuated joints.
        qvel_idx: (robots, 25) dof addresses of the actuated joints.
        sensor_adr: (robots, 4) sensordata addresses of the gyro, the accelerometer, the torso
            quaternion and the first of the 8 contiguous FSRs.
        noise: (robots, k) noise added to the columns ``noise_cols`` (k may be 0).
        noise_cols: (k,) columns of the noise.
        low: (72,) lower bounds (the first 25: the joint limits the encoders read within).
        high: (72,) upper bounds.
        goal: (robots, 3) the goal in each odometry frame.
        full_cols: (26,) ``joints_to_full`` as a column index of the 25 encoder angles.
        links: ``leg_chains()[0]``.
        link_joints: ``leg_chains()[1]``.
        link_lengths: ``leg_chains()[2]``.
        soles: ``leg_chains()[3]``.
        odometry: (robots, ``ODOMETRY_STATE``) state, updated in place.
        switch_ratio: ``LegOdometry.switch_ratio``.
        reset: restart the odometry frame at the current torso pose (support: the left foot).

    Returns:
        (robots, ``PROPRIO_WIDTH``) float32, a fresh array.
    """
    n = qpos_idx.shape[0]
    out = np.empty((n, PROPRIO_WIDTH), dtype=np.float32)
    buf = np.empty(PROPRIO_WIDTH)
    full = np.empty(full_cols.shape[0])
    in_soles = np.empty((2, 3))
    tmp = np.empty(3)
    for i in range(n):
        for j in range(25):
            buf[j] = qpos[qpos_idx[i, j]]
            buf[25 + j] = qvel[qvel_idx[i, j]]
        g, a, q, f = sensor_adr[i, 0], sensor_adr[i, 1], sensor_adr[i, 2], sensor_adr[i, 3]
        for j in range(3):
            buf[50 + j] = sensordata[g + j]
            buf[53 + j] = sensordata[a + j]
        w, x, y, z = sensordata[q], sensordata[q + 1], sensordata[q + 2], sensordata[q + 3]
        buf[56] = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        buf[57] = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
        for j in range(8):
            buf[58 + j] = sensordata[f + j]
        for j in range(noise.shape[1]):
            buf[noise_cols[j]] += noise[i, j]
        for j in range(25):
            buf[j] = _clip(buf[j], low[j], high[j])
        for j in range(full.shape[0]):
            full[j] = buf[full_cols[j]]
        for leg in range(2):
            _torso_in_sole(full, links[leg], link_joints[leg], link_lengths[leg], soles[leg], in_soles[leg])
        state = odometry[i]
        if reset:
            state[0] = 0.0
            state[4:7] = 0.0
            _inverse_into(in_soles[0], tmp)
            _compose_into(state[4:7], tmp, state[1:4])
        else:
            left = buf[58] + (buf[59] + buf[60] + buf[61])
            right = buf[62] + (buf[63] + buf[64] + buf[65])
            support = int(state[0])
            other = 1 - support
            loads = (left, right)
            if loads[other] > switch_ratio * loads[support] + 1e-6:
                # hand the odometry over to the new support foot at the current torso pose
                _inverse_into(in_soles[other], tmp)
                _compose_into(state[4:7], tmp, state[1:4])
                support = other
                state[0] = support
            _compose_into(state[1:4], in_soles[support], state[4:7])
        for j in range(3):
            buf[66 + j] = state[4 + j]
            buf[69 + j] = goal[i, j]
        for j in range(PROPRIO_WIDTH):
            out[i, j] = _clip(buf[j], low[j], high[j])
    return out
