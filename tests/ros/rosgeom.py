"""Pose arithmetic for the ROS integration test (quaternions as (x, y, z, w); no numpy)."""
import math


def qmul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def qconj(q):
    return (-q[0], -q[1], -q[2], q[3])


def qrot(q, v):
    x, y, z, _ = qmul(qmul(q, (v[0], v[1], v[2], 0.0)), qconj(q))
    return (x, y, z)


def compose(a, b):
    """a * b for poses (t, q)."""
    ta, qa = a
    tb, qb = b
    r = qrot(qa, tb)
    return ((ta[0] + r[0], ta[1] + r[1], ta[2] + r[2]), qmul(qa, qb))


def inverse(a):
    t, q = a
    qi = qconj(q)
    r = qrot(qi, t)
    return ((-r[0], -r[1], -r[2]), qi)


def error(estimate, truth):
    """(translation m, rotation rad) of estimate against truth."""
    d = compose(inverse(truth), estimate)
    t = math.sqrt(sum(
        (estimate[0][i] - truth[0][i]) ** 2 for i in range(3)))
    w = min(1.0, abs(d[1][3]))
    return t, 2.0 * math.acos(w)


def from_rpy(xyz, rpy):
    r, p, y = rpy
    cr, sr = math.cos(r / 2), math.sin(r / 2)
    cp, sp = math.cos(p / 2), math.sin(p / 2)
    cy, sy = math.cos(y / 2), math.sin(y / 2)
    q = (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
         cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)
    return (tuple(xyz), q)


def to_rpy(q):
    x, y, z, w = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return (roll, pitch, yaw)


def from_msg_pose(p):
    return ((p.position.x, p.position.y, p.position.z),
            (p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w))


def from_msg_transform(t):
    return ((t.translation.x, t.translation.y, t.translation.z),
            (t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w))
