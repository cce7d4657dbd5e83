"""The threaded contact between bolt and block (PyBullet has none), applied every physics step.

A geometric state machine (free, on_start, engaged, jammed, seated) whose penalty forces and
torques go to the bolt and, opposite, to the block.

The geometry (hole-frame coordinates, unwrapped rotation, sawtooth thread start, helix, hole
profile, jam test, stable stiffness) lives in small pure functions of plain floats; the class
`ThreadCoupling` reads the two poses and velocities, evaluates them and applies one wrench to
each body. docs/thread.md describes the model, the states, the parameters and the frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import pybullet as pb

from skilllang.cell.parts import MAX_PART_VELOCITY, BlockGeometry, BoltGeometry, check_fit

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]  # x, y, z, w (PyBullet order)

TWO_PI = 2.0 * math.pi
STATES: tuple[str, ...] = ("free", "on_start", "engaged", "jammed", "seated")
STATE_CODE: dict[str, int] = {name: i for i, name in enumerate(STATES)}
_IN_THREAD = ("engaged", "jammed", "seated")


# ----------------------------------------------------------------------------------------------
# Parameters


@dataclass(frozen=True)
class ThreadParams:
    """Physical parameters of the threaded contact (SI). Geometry (pitch, radii, thread length,
    chamfer) comes from BoltGeometry and BlockGeometry; these are stiffness, friction, limits."""

    k_axial: float = 3000.0  # N/m, thread flank stiffness along the axis (helix and start ramp)
    k_radial: float = 3000.0  # N/m, thread centring stiffness, split over two points on the axis
    k_face: float = 10000.0  # N/m, block face, chamfer, bore wall and bolt head on the face
    k_seat_torsion: float = 5.0  # N*m/rad, clamping stiffness once seated (capped for stability)
    damping_ratio: float = 0.7  # of critical, on every penalty (relative velocity)
    mu: float = 0.3  # friction coefficient, wood on wood
    base_torque: float = 2e-4  # N*m, thread drag without load
    start_angle: float = 0.0  # rad, clockwise angle of the bolt (vs block) where the starts meet
    tilt_jam: float = math.radians(5.0)  # rad, engaged tilt beyond which the thread jams
    radial_jam_force: float = 20.0  # N, sum of the radial flank forces beyond which it jams
    jam_torque: float = 0.5  # N*m, extra friction torque while jammed
    engage_window: float = 0.5  # pitches: the tip must be this close to the start flank to engage
    face_depth_limit: float | None = None  # m, deeper is not a contact; None: block thickness
    held_mass: float = 0.5  # kg, effective mass of a hand (or fixture) holding a part
    held_inertia: float = 5e-4  # kg*m^2, its effective rotational inertia about the axis
    lock_force: float = 20.0  # N (and N*m), what a released bolt's self-locking thread holds
    max_omega_dt: float = 0.5  # stability bound on omega*dt for every penalty
    stiction: float = 0.5  # fraction of the relative slide the face friction removes per step
    k_bristle: float = 50.0  # N*m/rad, torsional stiffness of sticking thread friction
    time_step: float | None = None  # s; None: read PyBullet's fixedTimeStep

    def __post_init__(self) -> None:
        for name in (
            "k_axial", "k_radial", "k_face", "k_seat_torsion", "mu", "tilt_jam",
            "radial_jam_force", "held_mass", "held_inertia", "max_omega_dt", "engage_window",
            "lock_force", "k_bristle",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"ThreadParams.{name} must be a positive number, got {value!r}")
        for name in ("damping_ratio", "base_torque", "jam_torque"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"ThreadParams.{name} must be >= 0, got {value!r}")
        if not 0.0 < self.stiction <= 1.0:
            raise ValueError("ThreadParams.stiction must be in (0, 1]")
        if self.max_omega_dt >= 1.0:
            raise ValueError("ThreadParams.max_omega_dt must stay below 1 (explicit penalties)")
        for name in ("time_step", "face_depth_limit"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"ThreadParams.{name} must be positive or None, got {value!r}")


@dataclass(frozen=True)
class ThreadGeometry:
    """The hole-frame numbers the state machine needs, derived from the two parts."""

    pitch: float  # m per turn
    clearance: float  # m, hole radius minus shank radius
    chamfer: float  # m
    thread_length: float  # m, tip to the underside of the head
    shank_radius: float  # m
    head_radius: float  # m
    start_angle: float  # rad
    face: tuple[float, float, float, float]  # (x0, x1, y0, y1) of the +z face, hole frame

    @property
    def top(self) -> float:
        """Height of the thread's start flank: the bottom of the chamfer (hole frame z), m."""
        return -self.chamfer

    @staticmethod
    def of(bolt: BoltGeometry, block: BlockGeometry, params: ThreadParams) -> ThreadGeometry:
        return ThreadGeometry(
            pitch=bolt.pitch,
            clearance=block.hole_radius - bolt.shank_radius,
            chamfer=block.chamfer,
            thread_length=bolt.thread_length,
            shank_radius=bolt.shank_radius,
            head_radius=bolt.head_radius,
            start_angle=params.start_angle,
            face=block.face_bounds(),
        )


# ----------------------------------------------------------------------------------------------
# Pure geometry (plain floats: apply() runs every physics step)


def quat_conjugate(q: Quat) -> Quat:
    return (-q[0], -q[1], -q[2], q[3])


def quat_multiply(a: Quat, b: Quat) -> Quat:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def quat_rotate(q: Quat, v: Vec3) -> Vec3:
    """Rotate v by the unit quaternion q."""
    x, y, z, w = q
    vx, vy, vz = v
    # t = 2 q_vec x v ; v' = v + w t + q_vec x t
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (
        vx + w * tx + (y * tz - z * ty),
        vy + w * ty + (z * tx - x * tz),
        vz + w * tz + (x * ty - y * tx),
    )


def cross(a: Vec3, b: Vec3) -> Vec3:
    ax, ay, az = a
    bx, by, bz = b
    return (ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx)


def hole_coordinates(point: Vec3, hole_position: Vec3, hole_orientation: Quat) -> Vec3:
    """A world point in the hole frame."""
    d = (point[0] - hole_position[0], point[1] - hole_position[1], point[2] - hole_position[2])
    return quat_rotate(quat_conjugate(hole_orientation), d)


def wrap_angle(a: float) -> float:
    """a wrapped to (-pi, pi]."""
    w = math.fmod(a + math.pi, TWO_PI)
    if w <= 0.0:
        w += TWO_PI
    return w - math.pi


def unwrap_angle(previous: float, wrapped: float) -> float:
    """The unwrapped angle nearest to `previous` whose wrap is `wrapped` (counts whole turns)."""
    return previous + wrap_angle(wrapped - previous)


def twist_angle(q: Quat) -> float:
    """Rotation of q about its frame's z axis (the twist of a swing-twist split), in (-pi, pi]."""
    if q[2] == 0.0 and q[3] == 0.0:
        return math.pi  # a pure half-turn swing: the twist is undefined, take a half turn
    return wrap_angle(2.0 * math.atan2(q[2], q[3]))


def clockwise_angle(q_rel: Quat) -> float:
    """Bolt rotation relative to the hole, clockwise seen from the head (about the hole's -z)."""
    return -twist_angle(q_rel)


def tilt_angle(q_rel: Quat) -> float:
    """Angle between the bolt axis and the hole axis, rad, in [0, pi]."""
    return axis_tilt(quat_rotate(q_rel, (0.0, 0.0, 1.0)))


def axis_tilt(axis: Vec3) -> float:
    """Angle between a unit axis (in the hole frame) and the hole axis, rad, in [0, pi]."""
    return math.atan2(math.hypot(axis[0], axis[1]), axis[2])


def frac(x: float) -> float:
    return x - math.floor(x)


def ramp_turn(theta: float, start_angle: float) -> int:
    """Index of the thread-start ramp the bolt is on: whole turns past the start angle."""
    return math.floor((theta - start_angle) / TWO_PI)


def sawtooth_support(theta: float, start_angle: float, pitch: float, top: float) -> float:
    """Height of the start flank under the tip: falls one pitch per clockwise turn from `top`;
    turning counterclockwise it rises back to `top` and then drops one pitch (the notch)."""
    return top - pitch * frac((theta - start_angle) / TWO_PI)


def helix_height(theta: float, theta_e: float, pitch: float, top: float) -> float:
    """Where the engaged helix puts the tip: `top` at theta_e, one pitch deeper per turn."""
    return top - pitch * (theta - theta_e) / TWO_PI


def helical_error(pz: float, theta: float, theta_e: float, pitch: float, top: float) -> float:
    """Axial error of the tip from the helix, m (positive: the bolt is too far out)."""
    return pz - helix_height(theta, theta_e, pitch, top)


def seat_angle(theta_e: float, pitch: float, top: float, thread_length: float) -> float:
    """Clockwise angle at which the helix brings the head onto the face (tip at -thread_length)."""
    return theta_e + TWO_PI * (top + thread_length) / pitch


def _segment_distance(
    r: float, z: float, a: tuple[float, float], b: tuple[float, float]
) -> tuple[float, float, float]:
    """Distance from (r, z) to segment a-b and the unit vector from the segment to the point."""
    ex, ez = b[0] - a[0], b[1] - a[1]
    t = ((r - a[0]) * ex + (z - a[1]) * ez) / (ex * ex + ez * ez)
    t = min(1.0, max(0.0, t))
    cr, cz = a[0] + t * ex, a[1] + t * ez
    dr, dz = r - cr, z - cz
    d = math.hypot(dr, dz)
    return d, dr, dz


def hole_profile_contact(
    rho: float, z: float, clearance: float, chamfer: float
) -> tuple[float, float, float]:
    """Penetration of the tip centre into the block around the hole, in the (radial, axial) plane.

    The profile is the face z = 0 for rho >= c + w, a 45-degree chamfer down to (c, -w) and the
    bore wall rho = c below it (c: clearance, w: chamfer; the tip's radius is already taken off).
    Returns (depth, n_rho, n_z): depth > 0 inside the material, n the outward unit normal to push
    the tip along; (0, 0, 0) when there is no contact."""
    c, w = clearance, chamfer
    if rho <= c:
        return 0.0, 0.0, 0.0
    surface = 0.0 if rho >= c + w else rho - c - w
    if z >= surface:
        return 0.0, 0.0, 0.0
    far = 1.0  # m, far beyond the part: the segments stand for half-lines
    segments = [((c, -far), (c, -w)), ((c, -w), (c + w, 0.0)), ((c + w, 0.0), (far, 0.0))]
    if w == 0.0:
        segments = [((c, -far), (c, 0.0)), ((c, 0.0), (far, 0.0))]
    best = None
    for a, b in segments:
        d, dr, dz = _segment_distance(rho, z, a, b)
        if best is None or d < best[0]:
            best = (d, dr, dz)
    assert best is not None
    d, dr, dz = best
    if d <= 1e-15:
        return 0.0, 0.0, 0.0
    return d, -dr / d, -dz / d  # inside the material: push back out across the closest surface


def is_jammed(tilt: float, radial_force: float, tilt_limit: float, force_limit: float) -> bool:
    """The thread jams when the bolt is tilted too far or its flanks are loaded hard sideways."""
    return tilt > tilt_limit or radial_force > force_limit


def reduced_mass(a: float, b: float) -> float:
    """Effective mass of two bodies coupled by a spring (inf for a static or held-fast body)."""
    if math.isinf(a):
        return b
    if math.isinf(b):
        return a
    return a * b / (a + b)


def stable_stiffness(k: float, mass: float, dt: float, max_omega_dt: float) -> float:
    """k limited so that an explicit spring on `mass` keeps omega*dt <= max_omega_dt."""
    return min(k, mass * (max_omega_dt / dt) ** 2)


def damping_coefficient(k: float, mass: float, ratio: float, dt: float) -> float:
    """ratio of critical damping for (k, mass), limited to mass/dt so explicit damping is stable."""
    return min(2.0 * ratio * math.sqrt(k * mass), mass / dt)


def clip(x: float, limit: float) -> float:
    return max(-limit, min(limit, x))


def self_locking(mu: float, pitch: float, radius: float) -> bool:
    """A thread holds an axial load without turning when friction beats the lead angle."""
    return mu * radius > pitch / TWO_PI


def bristle_friction(
    theta: float, anchor: float, theta_dot: float, k: float, c: float, limit: float
) -> tuple[float, float]:
    """Coulomb friction about the axis as a stiff torsional bristle (Dahl-like), generalised on
    the clockwise angle: returns (torque, new anchor).

    The bristle, anchored at `anchor`, resists any turn with -k (theta - anchor) - c theta_dot;
    beyond `limit` it slips, dragging the anchor along. So a turn forced by a hand meets the
    full limit after limit / k of rotation, and a torque below the limit holds the bolt still."""
    spring = -k * (theta - anchor)
    if spring > limit:
        anchor = theta + limit / k
        spring = limit
    elif spring < -limit:
        anchor = theta - limit / k
        spring = -limit
    return clip(spring - c * theta_dot, limit), anchor


def initial_state(g: ThreadGeometry, rho: float, pz: float, theta: float) -> tuple[str, float]:
    """The state a bolt placed at (rho, pz, theta) is in, and theta_e for its helix: deeper
    than one pitch below the thread top and within the clearance means it is in the thread."""
    if rho < g.clearance and pz < g.top - g.pitch:
        theta_e = theta - TWO_PI * (g.top - pz) / g.pitch
        seated = pz <= -g.thread_length
        return ("seated" if seated else "engaged"), theta_e
    if rho < g.clearance + g.chamfer and pz < 0.0:
        return "on_start", 0.0
    return "free", 0.0


def next_state(
    g: ThreadGeometry,
    params: ThreadParams,
    state: str,
    theta_e: float,
    *,
    rho: float,
    pz: float,
    theta_prev: float,
    theta: float,
    tilt: float,
    radial_force: float,
) -> tuple[str, float]:
    """Advance the thread's state machine by geometry alone; returns (state, theta_e).

    theta_e is the clockwise angle at which the engaged helix stands at the thread top."""
    if state == "free":
        # below the face within the chamfer: the tip is in the hole's mouth (cone or bore wall
        # guide it), and the start flank will carry it once it gets down there
        if rho < g.clearance + g.chamfer and pz < 0.0:
            return "on_start", theta_e
        return "free", theta_e
    if state == "on_start":
        if pz >= 0.0 or rho >= g.clearance + g.chamfer:
            return "free", theta_e
        n0 = ramp_turn(theta_prev, g.start_angle)
        n1 = ramp_turn(theta, g.start_angle)
        support = sawtooth_support(theta_prev, g.start_angle, g.pitch, g.top)
        if n1 > n0 and pz < support + params.engage_window * g.pitch:
            # turned clockwise past the start with the tip on the flank: the threads interleave
            theta_e = g.start_angle + TWO_PI * (n1 - 1)
            jam = tilt > params.tilt_jam
            return ("jammed" if jam else "engaged"), theta_e
        return "on_start", theta_e
    if state == "engaged":
        if theta < theta_e + TWO_PI:
            return "on_start", theta_e  # unscrewed back onto the start flank
        if is_jammed(tilt, radial_force, params.tilt_jam, params.radial_jam_force):
            return "jammed", theta_e
        if theta >= seat_angle(theta_e, g.pitch, g.top, g.thread_length):
            return "seated", theta_e
        return "engaged", theta_e
    if state == "seated":
        if theta < seat_angle(theta_e, g.pitch, g.top, g.thread_length):
            return "engaged", theta_e
        return "seated", theta_e
    if state == "jammed":
        clear = tilt < 0.5 * params.tilt_jam and radial_force < 0.5 * params.radial_jam_force
        return ("engaged" if clear else "jammed"), theta_e
    raise ValueError(f"unknown thread state {state!r}; expected one of {STATES}")


# ----------------------------------------------------------------------------------------------
# The contact wrench (pure)


@dataclass
class _Wrench:
    """Forces at points and a pure torque on the bolt, all in the hole frame."""

    force: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    torque: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # about the bolt COM

    def add(self, f: Vec3, at: Vec3, com: Vec3) -> None:
        fx, fy, fz = f
        force, torque = self.force, self.torque
        force[0] += fx
        force[1] += fy
        force[2] += fz
        # (at - com) x f, written out
        rx, ry, rz = at[0] - com[0], at[1] - com[1], at[2] - com[2]
        torque[0] += ry * fz - rz * fy
        torque[1] += rz * fx - rx * fz
        torque[2] += rx * fy - ry * fx


class Kinematics(NamedTuple):
    """What the contact wrench depends on, in the hole frame (SI)."""

    tip: Vec3  # bolt tip centre
    axis: Vec3  # bolt +z (tip to head), unit
    com: Vec3  # bolt centre of mass
    theta: float  # clockwise angle, unwrapped
    theta_e: float  # helix reference angle (engaged, jammed, seated)
    theta_dot: float  # relative clockwise spin, rad/s
    v_rel: Vec3  # bolt material point at the tip relative to the block's there, m/s
    w_rel: Vec3  # relative angular velocity, rad/s
    m_axial: float  # effective mass along the axis, kg
    m_perp: float  # effective mass across it at the tip, kg
    i_eff: float  # effective inertia about the axis, kg*m^2
    dt: float  # physics time step, s
    anchor: float  # bristle anchor angle of the thread friction
    face_depth_limit: float  # m


class ContactWrench(NamedTuple):
    """The thread's wrench on the bolt (hole frame, torque about the bolt's COM) and its parts."""

    force: Vec3
    torque: Vec3
    axial_force: float
    radial_force: tuple[float, float]
    radial_load: float  # sum of the radial contact forces' magnitudes
    head_force: float
    friction_torque: float  # clockwise-positive
    axis_torque: float  # whole torque about the axis, clockwise-positive
    helix_error: float
    anchor: float  # new bristle anchor


def contact_wrench(
    g: ThreadGeometry, p: ThreadParams, state: str, kin: Kinematics
) -> ContactWrench:
    """The penalty forces, lead torques and friction of one physics step in `state` (pure)."""
    tip, axis, com = kin.tip, kin.axis, kin.com
    v_rel, w_rel, theta_dot = kin.v_rel, kin.w_rel, kin.theta_dot
    m_axial, m_perp, i_eff, dt = kin.m_axial, kin.m_perp, kin.i_eff, kin.dt
    rho = math.hypot(tip[0], tip[1])

    def spring(k: float, m: float) -> tuple[float, float]:
        ks = stable_stiffness(k, m, dt, p.max_omega_dt)
        return ks, damping_coefficient(ks, m, p.damping_ratio, dt)

    wrench = _Wrench()
    f_axial = 0.0  # flank and face force along the hole axis on the bolt
    radial_sum = 0.0  # sum of the radial contact forces' magnitudes (loads the flanks)
    f_radial = (0.0, 0.0)  # net radial force on the bolt
    f_head = 0.0
    tau_theta = 0.0  # generalised torque on the clockwise angle, except friction
    e = 0.0  # helical error (engaged, jammed, seated)
    lead = g.pitch / TWO_PI

    if state in ("free", "on_start"):
        x0, x1, y0, y1 = g.face
        on_face = x0 <= tip[0] <= x1 and y0 <= tip[1] <= y1
        depth, n_r, n_z = hole_profile_contact(rho, tip[2], g.clearance, g.chamfer)
        if on_face and 0.0 < depth < kin.face_depth_limit:
            ux, uy = (tip[0] / rho, tip[1] / rho) if rho > 1e-12 else (1.0, 0.0)
            n = (n_r * ux, n_r * uy, n_z)
            k, d = spring(p.k_face, m_perp)
            vn = v_rel[0] * n[0] + v_rel[1] * n[1] + v_rel[2] * n[2]
            fn = max(0.0, k * depth - d * vn)
            # Coulomb friction along the surface, never more than stops the slide this step
            vt = (v_rel[0] - vn * n[0], v_rel[1] - vn * n[1], v_rel[2] - vn * n[2])
            speed = math.sqrt(vt[0] ** 2 + vt[1] ** 2 + vt[2] ** 2)
            stop = p.stiction * m_perp * speed / dt
            ft = min(p.mu * fn, stop) / speed if speed > 0 else 0.0
            f = (fn * n[0] - ft * vt[0], fn * n[1] - ft * vt[1], fn * n[2] - ft * vt[2])
            wrench.add(f, tip, com)
            f_axial += f[2]
            f_radial = (f[0], f[1])
            radial_sum += math.hypot(f[0], f[1])
        if state == "on_start":
            support = sawtooth_support(kin.theta, g.start_angle, g.pitch, g.top)
            depth = support - tip[2]
            if depth > 0.0:
                k, d = spring(p.k_axial, m_axial)
                # the ramp sinks as the bolt turns clockwise
                rate = -lead * theta_dot - v_rel[2]
                fz = max(0.0, k * depth + d * rate)
                wrench.add((0.0, 0.0, fz), tip, com)
                f_axial += fz
                tau_theta += fz * lead  # pushing on the ramp turns the bolt down it
    else:
        seated = state == "seated"
        z_ref = -g.thread_length if seated else helix_height(
            kin.theta, kin.theta_e, g.pitch, g.top
        )
        e = tip[2] - z_ref
        e_dot = v_rel[2] + (0.0 if seated else lead * theta_dot)
        k, d = spring(p.k_axial, m_axial)
        f_axial = -k * e - d * e_dot
        wrench.add((0.0, 0.0, f_axial), tip, com)
        if not seated:
            tau_theta += f_axial * lead  # the flank's slope turns an axial push into torque
        # radial centring at the tip and where the axis crosses the thread top: the pair
        # gives the cross force for an offset and the restoring moment for a tilt
        kr, dr = spring(p.k_radial, m_perp)
        points = [tip]
        if tip[2] < g.top and axis[2] > 1e-6:
            t = (g.top - tip[2]) / axis[2]
            points.append((tip[0] + t * axis[0], tip[1] + t * axis[1], g.top))
        share = 1.0 / len(points)
        fx_sum = fy_sum = 0.0
        for q in points:
            wq = cross(w_rel, (q[0] - tip[0], q[1] - tip[1], q[2] - tip[2]))
            vx, vy = v_rel[0] + wq[0], v_rel[1] + wq[1]
            fx = -share * (kr * q[0] + dr * vx)
            fy = -share * (kr * q[1] + dr * vy)
            wrench.add((fx, fy, 0.0), q, com)
            fx_sum += fx
            fy_sum += fy
            radial_sum += math.hypot(fx, fy)
        f_radial = (fx_sum, fy_sum)
        # the head on the face
        lh = g.thread_length
        head = (tip[0] + lh * axis[0], tip[1] + lh * axis[1], tip[2] + lh * axis[2])
        if head[2] < 0.0:
            kf, df = spring(p.k_face, m_axial)
            wh = cross(w_rel, (head[0] - tip[0], head[1] - tip[1], head[2] - tip[2]))
            f_head = max(0.0, -kf * head[2] - df * (v_rel[2] + wh[2]))
            wrench.add((0.0, 0.0, f_head), head, com)
        if seated:
            over = kin.theta - seat_angle(kin.theta_e, g.pitch, g.top, g.thread_length)
            if over > 0.0:
                ks = stable_stiffness(p.k_seat_torsion, i_eff, dt, p.max_omega_dt)
                cs = damping_coefficient(ks, i_eff, p.damping_ratio, dt)
                tau_theta += -ks * over - cs * theta_dot

    # friction about the axis: stops the relative spin if it can, never exceeds the limit
    r_mean = 0.5 * (g.shank_radius + g.head_radius)
    limit = p.mu * (abs(f_axial) + radial_sum) * g.shank_radius + p.mu * f_head * r_mean
    if state != "free":
        limit += p.base_torque
    if state == "jammed":
        limit += p.jam_torque
    kb = stable_stiffness(p.k_bristle, i_eff, dt, p.max_omega_dt)
    cb = damping_coefficient(kb, i_eff, p.damping_ratio, dt)
    tau_f, anchor = bristle_friction(kin.theta, kin.anchor, theta_dot, kb, cb, limit)
    wrench.torque[2] -= tau_theta + tau_f  # clockwise is about the hole's -z
    return ContactWrench(
        force=(wrench.force[0], wrench.force[1], wrench.force[2]),
        torque=(wrench.torque[0], wrench.torque[1], wrench.torque[2]),
        axial_force=f_axial, radial_force=f_radial, radial_load=radial_sum, head_force=f_head,
        friction_torque=tau_f, axis_torque=tau_theta + tau_f, helix_error=e, anchor=anchor,
    )


# ----------------------------------------------------------------------------------------------
# The coupling


class _Pose(NamedTuple):
    tip: Vec3  # hole frame
    axis: Vec3  # bolt +z in the hole frame
    com: Vec3  # bolt centre of mass, hole frame
    q_rel: Quat  # bolt orientation relative to the block (hole) frame
    hole_pos: Vec3  # world
    q_hole: Quat  # world orientation of the hole frame (= the block's)
    pos_b: Vec3  # bolt COM, world
    pos_k: Vec3  # block COM, world


class ThreadCoupling:
    """The threaded contact between one bolt and one block, applied before every physics step.

    Disables PyBullet's own collision between the two bodies (the face, chamfer, bore and head
    contacts are penalties here). Forces and torques go to the bolt and their opposite to the
    block, in the world frame, so sensors behind either grasp feel them."""

    def __init__(
        self,
        client: int,
        bolt_id: int,
        block_id: int,
        bolt: BoltGeometry,
        block: BlockGeometry,
        params: ThreadParams | None = None,
    ) -> None:
        check_fit(bolt, block)
        self.client = client
        self.bolt_id = bolt_id
        self.block_id = block_id
        self.bolt = bolt
        self.block = block
        self.params = params if params is not None else ThreadParams()
        self.geometry = ThreadGeometry.of(bolt, block, self.params)
        pb.setCollisionFilterPair(bolt_id, block_id, -1, -1, 0, physicsClientId=client)
        for body in (bolt_id, block_id):  # else torques above I*100/dt are lost (see parts.py)
            pb.changeDynamics(body, -1, maxJointVelocity=MAX_PART_VELOCITY, physicsClientId=client)
        self._held_override: tuple[bool | None, bool | None] = (None, None)
        self._self_locking = self_locking(self.params.mu, bolt.pitch, bolt.shank_radius)
        self._lock: int | None = None
        # the tip is inside the block anywhere under the face, down to its far side
        limit = self.params.face_depth_limit
        self._face_depth_limit = block.depth if limit is None else limit
        self.reset()

    # -- set-up ------------------------------------------------------------------------------

    def reset(self) -> None:
        """Re-read masses and the time step, take the current angle, and take the state from
        the parts' poses (`initial_state`: a bolt placed deep in the hole starts engaged)."""
        c = self.client
        self.dt = self.params.time_step or pb.getPhysicsEngineParameters(physicsClientId=c)[
            "fixedTimeStep"
        ]
        info_b = pb.getDynamicsInfo(self.bolt_id, -1, physicsClientId=c)
        info_k = pb.getDynamicsInfo(self.block_id, -1, physicsClientId=c)
        self._m_bolt = info_b[0]
        self._i_bolt = info_b[2]
        self._m_block = info_k[0] if info_k[0] > 0.0 else math.inf
        self._i_block = info_k[2] if info_k[0] > 0.0 else (math.inf,) * 3
        self._com_bolt = (info_b[3][0], info_b[3][1], info_b[3][2])  # COM in the bolt part frame
        hp = self.block.hole_position
        com_k = info_k[3]
        self._hole_in_block = (hp[0] - com_k[0], hp[1] - com_k[1], hp[2] - com_k[2])
        if self._lock is not None:
            pb.removeConstraint(self._lock, physicsClientId=c)
            self._lock = None
        self._n_constraints = -1
        self._held = (False, False)
        self._radial_load = 0.0
        self._last_force_world: Vec3 = (0.0, 0.0, 0.0)
        self._last_torque_world: Vec3 = (0.0, 0.0, 0.0)
        pose = self._poses()
        self.theta = clockwise_angle(pose.q_rel)
        self._anchor = self.theta
        rho = math.hypot(pose.tip[0], pose.tip[1])
        self.state, self.theta_e = initial_state(self.geometry, rho, pose.tip[2], self.theta)
        self._update_diag(pose, 0.0, (0.0, 0.0), 0.0, 0.0)

    def set_held(self, bolt: bool | None = None, block: bool | None = None) -> None:
        """Override the automatic detection (a constraint attached to the body) of whether a hand
        or fixture holds each part; None restores the detection."""
        self._held_override = (bolt, block)
        self._n_constraints = -1

    # -- per step ------------------------------------------------------------------------------

    def _detect_held(self) -> tuple[bool, bool]:
        c = self.client
        n = pb.getNumConstraints(physicsClientId=c)
        if n != self._n_constraints:
            self._n_constraints = n
            held_b = held_k = False
            for i in range(n):
                uid = pb.getConstraintUniqueId(i, physicsClientId=c)
                info = pb.getConstraintInfo(uid, physicsClientId=c)
                ends = (info[0], info[2])
                if self.bolt_id in ends and self.block_id not in ends:
                    held_b = True
                if self.block_id in ends and self.bolt_id not in ends:
                    held_k = True
            self._held = (held_b, held_k)
        ob, ok = self._held_override
        return (self._held[0] if ob is None else ob, self._held[1] if ok is None else ok)

    def _poses(self) -> _Pose:
        """Both bodies' poses, expressed in the hole frame where the state machine works."""
        c = self.client
        pos_b, q_b = pb.getBasePositionAndOrientation(self.bolt_id, physicsClientId=c)
        pos_k, q_k = pb.getBasePositionAndOrientation(self.block_id, physicsClientId=c)
        off = quat_rotate(q_k, self._hole_in_block)
        hole_pos = (pos_k[0] + off[0], pos_k[1] + off[1], pos_k[2] + off[2])
        q_rel = quat_multiply(quat_conjugate(q_k), q_b)
        com = hole_coordinates(pos_b, hole_pos, q_k)
        axis = quat_rotate(q_rel, (0.0, 0.0, 1.0))
        cb = quat_rotate(q_rel, self._com_bolt)
        tip = (com[0] - cb[0], com[1] - cb[1], com[2] - cb[2])
        return _Pose(tip, axis, com, q_rel, hole_pos, q_k, pos_b, pos_k)

    def _relative_velocity(self, pose: _Pose) -> tuple[Vec3, Vec3]:
        """Velocity of the bolt's material point at the tip relative to the block's material
        point there, and the relative angular velocity, both in the hole frame."""
        c = self.client
        v_b, w_b = pb.getBaseVelocity(self.bolt_id, physicsClientId=c)
        v_k, w_k = pb.getBaseVelocity(self.block_id, physicsClientId=c)
        qi = quat_conjugate(pose.q_hole)
        tip_w = quat_rotate(pose.q_hole, pose.tip)
        tip_w = (pose.hole_pos[0] + tip_w[0], pose.hole_pos[1] + tip_w[1],
                 pose.hole_pos[2] + tip_w[2])
        rb = (tip_w[0] - pose.pos_b[0], tip_w[1] - pose.pos_b[1], tip_w[2] - pose.pos_b[2])
        rk = (tip_w[0] - pose.pos_k[0], tip_w[1] - pose.pos_k[1], tip_w[2] - pose.pos_k[2])
        ob = cross(w_b, rb)
        ok = cross(w_k, rk)
        v = (v_b[0] + ob[0] - v_k[0] - ok[0], v_b[1] + ob[1] - v_k[1] - ok[1],
             v_b[2] + ob[2] - v_k[2] - ok[2])
        w = (w_b[0] - w_k[0], w_b[1] - w_k[1], w_b[2] - w_k[2])
        return quat_rotate(qi, v), quat_rotate(qi, w)

    def _effective_masses(
        self, pose: _Pose, held_b: bool, held_k: bool
    ) -> tuple[float, float, float]:
        """Effective masses of the coupled pair at the tip, along the axis and across it, and
        the effective inertia about the axis."""
        p = self.params
        m_k = self._m_block + (p.held_mass if held_k else 0.0)
        i_b = self._i_bolt[2] + (p.held_inertia if held_b else 0.0)
        i_k = self._i_block[2] + (p.held_inertia if held_k else 0.0)
        if held_b:
            m_b = m_perp = self._m_bolt + p.held_mass
        else:
            # a sideways push at the tip of a free bolt also turns it about its centre of mass
            m_b = self._m_bolt
            r = (pose.tip[0] - pose.com[0], pose.tip[1] - pose.com[1], pose.tip[2] - pose.com[2])
            lever2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
            m_perp = 1.0 / (1.0 / self._m_bolt + lever2 / self._i_bolt[0])
        return reduced_mass(m_b, m_k), reduced_mass(m_perp, m_k), reduced_mass(i_b, i_k)

    def _update_lock(self, held_b: bool) -> bool:
        """A released bolt in a self-locking thread stays where it is: hold it to the block with
        a fixed constraint of finite force until a hand takes it again. Returns locked."""
        c = self.client
        want = (not held_b) and self._self_locking and self.state in _IN_THREAD
        if want and self._lock is None:
            pos_k, q_k = pb.getBasePositionAndOrientation(self.block_id, physicsClientId=c)
            pos_b, q_b = pb.getBasePositionAndOrientation(self.bolt_id, physicsClientId=c)
            inv_p, inv_q = pb.invertTransform(pos_k, q_k)
            rel_p, rel_q = pb.multiplyTransforms(inv_p, inv_q, pos_b, q_b)
            self._lock = pb.createConstraint(
                self.block_id, -1, self.bolt_id, -1, pb.JOINT_FIXED, [0, 0, 0], rel_p, [0, 0, 0],
                parentFrameOrientation=rel_q, physicsClientId=c,
            )
            pb.changeConstraint(self._lock, maxForce=self.params.lock_force, physicsClientId=c)
        elif not want and self._lock is not None:
            pb.removeConstraint(self._lock, physicsClientId=c)
            self._lock = None
        return self._lock is not None

    def apply(self) -> None:
        """Compute this physics step's thread wrench and apply it (call before stepSimulation)."""
        p = self.params
        g = self.geometry
        c = self.client
        pose = self._poses()
        tip, axis, com = pose.tip, pose.axis, pose.com
        theta_prev = self.theta
        self.theta = unwrap_angle(theta_prev, clockwise_angle(pose.q_rel))
        tilt = axis_tilt(axis)  # = tilt_angle(pose.q_rel): the axis is that rotation's z
        rho = math.hypot(tip[0], tip[1])
        self.state, self.theta_e = next_state(
            g, p, self.state, self.theta_e, rho=rho, pz=tip[2], theta_prev=theta_prev,
            theta=self.theta, tilt=tilt, radial_force=self._radial_load,
        )
        if self.state == "free" and tip[2] >= 0.0 and self._lock is None:
            # above the face plane nothing touches: skip the velocities and the wrench
            self._anchor = self.theta
            self._radial_load = 0.0
            self._last_force_world = self._last_torque_world = (0.0, 0.0, 0.0)
            self._update_diag(pose, 0.0, (0.0, 0.0), 0.0, 0.0)
            return
        held_b, held_k = self._detect_held()
        if self._update_lock(held_b):
            self._last_force_world = self._last_torque_world = (0.0, 0.0, 0.0)
            self._update_diag(pose, 0.0, (0.0, 0.0), 0.0, 0.0)
            return
        v_rel, w_rel = self._relative_velocity(pose)
        m_axial, m_perp, i_eff = self._effective_masses(pose, held_b, held_k)
        kin = Kinematics(
            tip=tip, axis=axis, com=com, theta=self.theta, theta_e=self.theta_e,
            theta_dot=-w_rel[2], v_rel=v_rel, w_rel=w_rel, m_axial=m_axial, m_perp=m_perp,
            i_eff=i_eff, dt=self.dt, anchor=self._anchor, face_depth_limit=self._face_depth_limit,
        )
        w = contact_wrench(g, p, self.state, kin)
        self._anchor = w.anchor
        self._radial_load = w.radial_load

        # to the world frame; the block gets the opposite wrench
        q_k = pose.q_hole
        f_w = quat_rotate(q_k, w.force)
        t_w = quat_rotate(q_k, w.torque)
        pb.applyExternalForce(self.bolt_id, -1, f_w, pose.pos_b, pb.WORLD_FRAME, physicsClientId=c)
        pb.applyExternalTorque(self.bolt_id, -1, t_w, pb.WORLD_FRAME, physicsClientId=c)
        if not math.isinf(self._m_block):
            # the opposite force at the same point, so the block also feels the moment of its arm
            neg_f = (-f_w[0], -f_w[1], -f_w[2])
            neg_t = (-t_w[0], -t_w[1], -t_w[2])
            pb.applyExternalForce(
                self.block_id, -1, neg_f, pose.pos_b, pb.WORLD_FRAME, physicsClientId=c
            )
            pb.applyExternalTorque(self.block_id, -1, neg_t, pb.WORLD_FRAME, physicsClientId=c)
        self._last_force_world = f_w
        self._last_torque_world = t_w
        self._update_diag(
            pose, w.axial_force, w.radial_force, w.friction_torque, w.head_force, w.axis_torque,
            w.helix_error,
        )

    def _update_diag(
        self,
        pose: _Pose,
        f_axial: float,
        f_radial: tuple[float, float],
        tau_f: float,
        f_head: float,
        torque: float = 0.0,
        helix_error: float = 0.0,
    ) -> None:
        # kept raw: diagnostics() builds the dict only when someone asks (not every step)
        self._diag_raw = (
            pose, f_axial, f_radial, tau_f, f_head, torque, helix_error, self.theta, self.state
        )

    def wrench_on_bolt(self) -> tuple[Vec3, Vec3]:
        """The force (at the bolt's COM) and torque the last apply() put on the bolt, world."""
        return self._last_force_world, self._last_torque_world

    def diagnostics(self) -> dict[str, float]:
        """Ground truth of the last apply(): depth (m, tip below the hole entrance), turns
        (clockwise, unwrapped, since reset), engaged_turns (clockwise turns past the thread top
        on the engaged helix: (L - chamfer) / P at seating; 0 outside the thread), state_code
        (index in STATES), axial_force and radial_force (N,
        on the bolt, hole frame), friction_torque and axis_torque (N*m, the friction part and the
        whole torque about the axis on the bolt, clockwise-positive), head_force (N),
        helix_error (m, tip above its helix position; 0 unless engaged/jammed/seated),
        tilt (rad), radial_offset (m)."""
        pose, f_axial, f_radial, tau_f, f_head, torque, e, theta, state = self._diag_raw
        tip = pose.tip
        return {
            "depth": -tip[2],
            "turns": theta / TWO_PI,
            "engaged_turns": (theta - self.theta_e) / TWO_PI if state in _IN_THREAD else 0.0,
            "state_code": float(STATE_CODE[state]),
            "axial_force": f_axial,
            "radial_force": math.hypot(f_radial[0], f_radial[1]),
            "radial_force_x": f_radial[0],
            "radial_force_y": f_radial[1],
            "friction_torque": tau_f,
            "head_force": f_head,
            "axis_torque": torque,
            "helix_error": e,
            "tilt": tilt_angle(pose.q_rel),
            "radial_offset": math.hypot(tip[0], tip[1]),
        }
