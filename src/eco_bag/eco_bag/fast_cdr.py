"""Direct CDR readers for the three high-volume evaluation topics.

rclpy's deserialize_message builds one Python object per field: a 200-point plan costs
~2 ms, which made a 60 s run take 15 s to evaluate. These readers pull only the numbers
the evaluator needs straight out of the little-endian CDR bytes (XCDR1, as rmw_fastrtps
writes them; alignment counted from after the 4-byte encapsulation header). Plans whose
points all have one position, velocity and acceleration are read with one numpy view;
anything else takes the general path. Tests check both against rclpy's deserializer.
"""
from __future__ import annotations

import struct

import numpy as np


class CdrError(ValueError):
    """The bytes are not the CDR message the reader expects."""


_U32 = struct.Struct('<I')
_I32U32 = struct.Struct('<iI')
_F64 = struct.Struct('<d')
# A plan point with positions, velocities, accelerations of length 1 and no effort that
# starts at 4 mod 8 is 56 bytes (with two alignment pads) and ends at 4 mod 8 again.
_POINT = np.dtype([('n_p', '<u4'), ('p', '<f8'), ('n_v', '<u4'), ('pad_v', '<u4'),
                   ('v', '<f8'), ('n_a', '<u4'), ('pad_a', '<u4'), ('a', '<f8'),
                   ('n_e', '<u4'), ('sec', '<i4'), ('nsec', '<u4')])
_POINT_SIZE = 56
assert _POINT.itemsize == _POINT_SIZE


class _Reader:
    __slots__ = ('buf', 'pos')

    def __init__(self, data: bytes):
        if len(data) < 4 or data[1] not in (0x01, 0x03):
            raise CdrError('not little-endian CDR (encapsulation header '
                           f'{bytes(data[:4]).hex() if data else "empty"})')
        self.buf = memoryview(data)[4:]
        self.pos = 0

    def align(self, n: int):
        self.pos += (-self.pos) % n

    def u32(self) -> int:
        self.align(4)
        value = _U32.unpack_from(self.buf, self.pos)[0]
        self.pos += 4
        return value

    def stamp(self) -> float:
        self.align(4)
        sec, nsec = _I32U32.unpack_from(self.buf, self.pos)
        self.pos += 8
        return sec + nsec * 1e-9

    def skip_string(self):
        n = self.u32()
        if self.pos + n > len(self.buf):
            raise CdrError('string runs past the end of the message')
        self.pos += n

    def f64(self) -> float:
        self.align(8)
        value = _F64.unpack_from(self.buf, self.pos)[0]
        self.pos += 8
        return value

    def f64_seq(self) -> np.ndarray:
        n = self.u32()
        if n == 0:
            return np.empty(0)
        self.align(8)
        end = self.pos + 8 * n
        if end > len(self.buf):
            raise CdrError('sequence runs past the end of the message')
        values = np.frombuffer(self.buf[self.pos:end], dtype='<f8')
        self.pos = end
        return values


def odometry(data: bytes) -> tuple[float, float, float]:
    """(header stamp, pose.position.x, twist.linear.x) of a nav_msgs/Odometry."""
    try:
        r = _Reader(data)
        stamp = r.stamp()
        r.skip_string()           # header.frame_id
        r.skip_string()           # child_frame_id
        s = r.f64()               # pose.pose.position.x
        r.pos += 8 * (2 + 4 + 36)  # position.y/z, orientation, covariance
        v = r.f64()               # twist.twist.linear.x
        return stamp, s, v
    except struct.error as err:
        raise CdrError(f'Odometry too short: {err}') from None


def accel_stamped(data: bytes) -> tuple[float, float]:
    """(header stamp, accel.linear.x) of a geometry_msgs/AccelStamped."""
    try:
        r = _Reader(data)
        stamp = r.stamp()
        r.skip_string()
        return stamp, r.f64()
    except struct.error as err:
        raise CdrError(f'AccelStamped too short: {err}') from None


def joint_trajectory(data: bytes):
    """(stamp, joint_names, t_rel, s, v, a) of a trajectory_msgs/JointTrajectory.

    t_rel is time_from_start; v is NaN and a is 0 where a point leaves them empty.
    """
    try:
        r = _Reader(data)
        stamp = r.stamp()
        r.skip_string()
        names = []
        for _ in range(r.u32()):
            n = r.u32()
            names.append(bytes(r.buf[r.pos:r.pos + n - 1]).decode())
            r.pos += n
        count = r.u32()
        if count and r.pos % 8 == 0:
            # first point starts 0 mod 8: read it the long way; the rest are then 4 mod 8
            first = _points_general(r, 1)
            rest = _points_fast(r, count - 1)
            if rest is None:
                rest = _points_general(r, count - 1)
            arrays = tuple(np.concatenate((f, g)) for f, g in zip(first, rest, strict=True))
        else:
            arrays = _points_fast(r, count)
            if arrays is None:
                arrays = _points_general(r, count)
        return (stamp, names, *arrays)
    except struct.error as err:
        raise CdrError(f'JointTrajectory too short: {err}') from None


def _points_fast(r: _Reader, count: int):
    if count == 0:
        return np.empty(0), np.empty(0), np.empty(0), np.empty(0)
    # (serialized buffers may carry padding or slack after the last point)
    if r.pos % 8 != 4 or r.pos + count * _POINT_SIZE > len(r.buf):
        return None
    pts = np.frombuffer(r.buf[r.pos:], dtype=_POINT, count=count)
    if not ((pts['n_p'] == 1).all() and (pts['n_v'] == 1).all() and (pts['n_a'] == 1).all()
            and (pts['n_e'] == 0).all()):
        return None
    r.pos += count * _POINT_SIZE
    t = pts['sec'].astype(float) + pts['nsec'] * 1e-9
    return t, pts['p'].copy(), pts['v'].copy(), pts['a'].copy()


def _points_general(r: _Reader, count: int):
    t = np.empty(count)
    s = np.empty(count)
    v = np.empty(count)
    a = np.empty(count)
    for i in range(count):
        pos = r.f64_seq()
        vel = r.f64_seq()
        acc = r.f64_seq()
        r.f64_seq()  # effort
        t[i] = r.stamp()
        if len(pos) == 0:
            raise CdrError(f'plan point {i} has no position')
        s[i] = pos[0]
        v[i] = vel[0] if len(vel) else np.nan
        a[i] = acc[0] if len(acc) else 0.0
    return t, s, v, a
