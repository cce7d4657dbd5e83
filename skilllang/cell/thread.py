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
from dataclasses import dataclass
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
    t = t if t > 0.0 else 0.0  # min(1.0, max(0.0, t)) without the calls, NaN alike
    t = t if t < 1.0 else 1.0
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


def side_wall_contact(
    px: float, py: float, face: tuple[float, float, float, float]
) -> tuple[float, float, float]:
    """The block's closest side wall to a tip centre under its face, inside its footprint.

    Returns (depth, n_x, n_y): how far inside the nearest of the four side faces the tip is and
    that face's outward normal (hole frame). A tip that went down beside the block and comes
    back under its face is pushed out through the side, as a real block's side stops it."""
    x0, x1, y0, y1 = face
    best = (px - x0, -1.0, 0.0)
    for depth, nx, ny in ((x1 - px, 1.0, 0.0), (py - y0, 0.0, -1.0), (y1 - py, 0.0, 1.0)):
        if depth < best[0]:
            best = (depth, nx, ny)
    return best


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
    if state in _IN_THREAD and pz > g.top:
        # pulled out above the thread's top (over a pitch off its helix): no flank holds it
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
    return ContactWrench(*_contact_wrench(g, p, state, *kin))


def _contact_wrench(
    g: ThreadGeometry, p: ThreadParams, state: str, tip: Vec3, axis: Vec3, com: Vec3,
    theta: float, theta_e: float, theta_dot: float, v_rel: Vec3, w_rel: Vec3, m_axial: float,
    m_perp: float, i_eff: float, dt: float, anchor: float, face_depth_limit: float,
) -> tuple:
    """contact_wrench on the fields of Kinematics, returning the fields of ContactWrench as a
    plain tuple (apply() calls it every physics step: no named tuples built or read).

    Each force f at a point a adds f to the force and (a - com) x f to the torque, written out
    per force with its zero components left out."""
    px, py, pz = tip
    rx, ry, rz = px - com[0], py - com[1], pz - com[2]  # tip - com, the lever of tip forces
    vx, vy, vz = v_rel
    rho = math.hypot(px, py)
    omega_dt2 = (p.max_omega_dt / dt) ** 2
    ratio = p.damping_ratio

    def spring(k: float, m: float) -> tuple[float, float]:
        # stable_stiffness and damping_coefficient written out, min(a, b) as b if b < a else a
        ks = m * omega_dt2
        ks = ks if ks < k else k
        c = 2.0 * ratio * math.sqrt(ks * m)
        c_max = m / dt
        return ks, c_max if c_max < c else c

    fx_w = fy_w = fz_w = 0.0  # the force on the bolt
    tx_w = ty_w = tz_w = 0.0  # the torque on it about its COM
    f_axial = 0.0  # flank and face force along the hole axis on the bolt
    radial_sum = 0.0  # sum of the radial contact forces' magnitudes (loads the flanks)
    f_radial = (0.0, 0.0)  # net radial force on the bolt
    f_head = 0.0
    tau_theta = 0.0  # generalised torque on the clockwise angle, except friction
    e = 0.0  # helical error (engaged, jammed, seated)
    pitch = g.pitch
    top = -g.chamfer  # = g.top
    lead = pitch / TWO_PI

    if state == "free" or state == "on_start":
        x0, x1, y0, y1 = g.face
        # off the face the profile's depth is not used: not computed
        if x0 <= px <= x1 and y0 <= py <= y1:
            depth, n_r, n_z = hole_profile_contact(rho, pz, g.clearance, g.chamfer)
            if 0.0 < depth < face_depth_limit:
                # closer to a side wall than to the face: in through the side (the min first,
                # since the tip on the face far from its edges is every step of a search)
                if min(px - x0, x1 - px, py - y0, y1 - py) < depth:
                    depth, nx, ny = side_wall_contact(px, py, g.face)
                    nz = 0.0
                else:
                    ux, uy = (px / rho, py / rho) if rho > 1e-12 else (1.0, 0.0)
                    nx, ny, nz = n_r * ux, n_r * uy, n_z
                k, d = spring(p.k_face, m_perp)
                vn = vx * nx + vy * ny + vz * nz
                fn = max(0.0, k * depth - d * vn)
                # Coulomb friction along the surface, never more than stops the slide this step
                sx, sy, sz = vx - vn * nx, vy - vn * ny, vz - vn * nz
                speed = math.sqrt(sx ** 2 + sy ** 2 + sz ** 2)
                stop = p.stiction * m_perp * speed / dt
                ft = min(p.mu * fn, stop) / speed if speed > 0 else 0.0
                fx, fy, fz = fn * nx - ft * sx, fn * ny - ft * sy, fn * nz - ft * sz
                fx_w += fx
                fy_w += fy
                fz_w += fz
                tx_w += ry * fz - rz * fy
                ty_w += rz * fx - rx * fz
                tz_w += rx * fy - ry * fx
                f_axial += fz
                f_radial = (fx, fy)
                radial_sum += math.hypot(fx, fy)
        if state == "on_start":
            turns = (theta - g.start_angle) / TWO_PI
            depth = top - pitch * (turns - math.floor(turns)) - pz  # sawtooth_support - pz
            if depth > 0.0:
                k, d = spring(p.k_axial, m_axial)
                # the ramp sinks as the bolt turns clockwise
                rate = -lead * theta_dot - vz
                fz = max(0.0, k * depth + d * rate)
                fz_w += fz
                tx_w += ry * fz
                ty_w -= rx * fz
                f_axial += fz
                tau_theta += fz * lead  # pushing on the ramp turns the bolt down it
    else:
        seated = state == "seated"
        z_ref = -g.thread_length if seated else top - pitch * (theta - theta_e) / TWO_PI
        e = pz - z_ref  # helical_error
        e_dot = vz + (0.0 if seated else lead * theta_dot)
        k, d = spring(p.k_axial, m_axial)
        f_axial = -k * e - d * e_dot
        fz_w += f_axial
        tx_w += ry * f_axial
        ty_w -= rx * f_axial
        if not seated:
            tau_theta += f_axial * lead  # the flank's slope turns an axial push into torque
        # radial centring at the tip and where the axis crosses the thread top: the pair
        # gives the cross force for an offset and the restoring moment for a tilt
        kr, dr = spring(p.k_radial, m_perp)
        ax, ay, az = axis
        wx, wy, wz = w_rel
        two_points = pz < top and az > 1e-6
        share = 0.5 if two_points else 1.0
        # at the tip (its material point moves with v_rel)
        fx = -share * (kr * px + dr * vx)
        fy = -share * (kr * py + dr * vy)
        fx_w += fx
        fy_w += fy
        tx_w -= rz * fy
        ty_w += rz * fx
        tz_w += rx * fy - ry * fx
        fx_sum, fy_sum = fx, fy
        radial_sum += math.hypot(fx, fy)
        if two_points:
            t = (top - pz) / az
            qx, qy = px + t * ax, py + t * ay
            dx, dy, dz = qx - px, qy - py, top - pz  # from the tip, for the rotation's part
            fx = -share * (kr * qx + dr * (vx + (wy * dz - wz * dy)))
            fy = -share * (kr * qy + dr * (vy + (wz * dx - wx * dz)))
            lx, ly, lz = qx - com[0], qy - com[1], top - com[2]
            fx_w += fx
            fy_w += fy
            tx_w -= lz * fy
            ty_w += lz * fx
            tz_w += lx * fy - ly * fx
            fx_sum += fx
            fy_sum += fy
            radial_sum += math.hypot(fx, fy)
        f_radial = (fx_sum, fy_sum)
        # the head on the face
        lh = g.thread_length
        hx, hy, hz = px + lh * ax, py + lh * ay, pz + lh * az
        if hz < 0.0:
            kf, df = spring(p.k_face, m_axial)
            wh_z = wx * (hy - py) - wy * (hx - px)  # (w_rel x (head - tip))_z
            f_head = max(0.0, -kf * hz - df * (vz + wh_z))
            fz_w += f_head
            tx_w += (hy - com[1]) * f_head
            ty_w -= (hx - com[0]) * f_head
        if seated:
            over = theta - seat_angle(theta_e, pitch, top, g.thread_length)
            if over > 0.0:
                ks, cs = spring(p.k_seat_torsion, i_eff)
                tau_theta += -ks * over - cs * theta_dot

    # friction about the axis: stops the relative spin if it can, never exceeds the limit
    r_mean = 0.5 * (g.shank_radius + g.head_radius)
    limit = p.mu * (abs(f_axial) + radial_sum) * g.shank_radius + p.mu * f_head * r_mean
    if state != "free":
        limit += p.base_torque
    if state == "jammed":
        limit += p.jam_torque
    kb, cb = spring(p.k_bristle, i_eff)
    tau_f, anchor = bristle_friction(theta, anchor, theta_dot, kb, cb, limit)
    tz_w -= tau_theta + tau_f  # clockwise is about the hole's -z
    return (
        (fx_w, fy_w, fz_w), (tx_w, ty_w, tz_w), f_axial, f_radial, radial_sum, f_head, tau_f,
        tau_theta + tau_f, e, anchor,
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
        self._held_masses: dict[bool, tuple[float, float, float]] = {}  # by held_k, bolt held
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
        """Both bodies' poses, expressed in the hole frame where the state machine works.

        (The quaternion products of quat_rotate and quat_multiply are written out: this runs
        every physics step.)"""
        c = self.client
        pos_b, q_b = pb.getBasePositionAndOrientation(self.bolt_id, physicsClientId=c)
        pos_k, q_k = pb.getBasePositionAndOrientation(self.block_id, physicsClientId=c)
        x, y, z, w = q_k
        # the hole's offset in the block, to the world: quat_rotate(q_k, hole_in_block)
        vx, vy, vz = self._hole_in_block
        tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
        hole_pos = (pos_k[0] + (vx + w * tx + (y * tz - z * ty)),
                    pos_k[1] + (vy + w * ty + (z * tx - x * tz)),
                    pos_k[2] + (vz + w * tz + (x * ty - y * tx)))
        # the bolt's COM in the hole frame: hole_coordinates(pos_b, hole_pos, q_k)
        x, y, z = -x, -y, -z  # the conjugate of q_k, world to hole frame
        vx, vy, vz = pos_b[0] - hole_pos[0], pos_b[1] - hole_pos[1], pos_b[2] - hole_pos[2]
        tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
        com = (vx + w * tx + (y * tz - z * ty), vy + w * ty + (z * tx - x * tz),
               vz + w * tz + (x * ty - y * tx))
        # q_rel = quat_multiply(quat_conjugate(q_k), q_b)
        bx, by, bz, bw = q_b
        q_rel = (w * bx + x * bw + y * bz - z * by, w * by - x * bz + y * bw + z * bx,
                 w * bz + x * by - y * bx + z * bw, w * bw - x * bx - y * by - z * bz)
        x, y, z, w = q_rel
        # the bolt axis: quat_rotate(q_rel, (0, 0, 1)), its zero terms left out
        tx, ty = 2.0 * y, 2.0 * -x
        axis = (w * tx - z * ty, w * ty + z * tx, 1.0 + (x * ty - y * tx))
        # the tip: the COM less quat_rotate(q_rel, COM in the bolt part frame)
        vx, vy, vz = self._com_bolt
        tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
        tip = (com[0] - (vx + w * tx + (y * tz - z * ty)),
               com[1] - (vy + w * ty + (z * tx - x * tz)),
               com[2] - (vz + w * tz + (x * ty - y * tx)))
        return _Pose(tip, axis, com, q_rel, hole_pos, q_k, pos_b, pos_k)

    def _relative_velocity(self, pose: _Pose) -> tuple[Vec3, Vec3]:
        """Velocity of the bolt's material point at the tip relative to the block's material
        point there, and the relative angular velocity, both in the hole frame (quat_rotate and
        cross written out)."""
        c = self.client
        (vbx, vby, vbz), (wbx, wby, wbz) = pb.getBaseVelocity(self.bolt_id, physicsClientId=c)
        (vkx, vky, vkz), (wkx, wky, wkz) = pb.getBaseVelocity(self.block_id, physicsClientId=c)
        tip, hole_pos, pos_b, pos_k = pose.tip, pose.hole_pos, pose.pos_b, pose.pos_k
        # the tip in the world: hole_pos + quat_rotate(q_hole, tip)
        x, y, z, w = pose.q_hole
        vx, vy, vz = tip
        tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
        px = hole_pos[0] + (vx + w * tx + (y * tz - z * ty))
        py = hole_pos[1] + (vy + w * ty + (z * tx - x * tz))
        pz = hole_pos[2] + (vz + w * tz + (x * ty - y * tx))
        # the material points there: v + w x r, r from each body's COM
        rx, ry, rz = px - pos_b[0], py - pos_b[1], pz - pos_b[2]
        obx, oby, obz = wby * rz - wbz * ry, wbz * rx - wbx * rz, wbx * ry - wby * rx
        rx, ry, rz = px - pos_k[0], py - pos_k[1], pz - pos_k[2]
        okx, oky, okz = wky * rz - wkz * ry, wkz * rx - wkx * rz, wkx * ry - wky * rx
        # both to the hole frame: quat_rotate(quat_conjugate(q_hole), .)
        x, y, z = -x, -y, -z
        vx, vy, vz = vbx + obx - vkx - okx, vby + oby - vky - oky, vbz + obz - vkz - okz
        tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
        v = (vx + w * tx + (y * tz - z * ty), vy + w * ty + (z * tx - x * tz),
             vz + w * tz + (x * ty - y * tx))
        vx, vy, vz = wbx - wkx, wby - wky, wbz - wkz
        tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
        return v, (vx + w * tx + (y * tz - z * ty), vy + w * ty + (z * tx - x * tz),
                   vz + w * tz + (x * ty - y * tx))

    def _effective_masses(
        self, pose: _Pose, held_b: bool, held_k: bool
    ) -> tuple[float, float, float]:
        """Effective masses of the coupled pair at the tip, along the axis and across it, and
        the effective inertia about the axis."""
        if held_b:
            # a held bolt's do not depend on the pose: computed once per reset and holding
            masses = self._held_masses.get(held_k)
            if masses is None:
                masses = self._held_masses[held_k] = self._masses(pose, True, held_k)
            return masses
        return self._masses(pose, False, held_k)

    def _masses(self, pose: _Pose, held_b: bool, held_k: bool) -> tuple[float, float, float]:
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

    def _update_lock(self, held_b: bool, held_k: bool = True) -> bool:
        """A released bolt (or nut) in a self-locking thread stays where it is: hold it to the
        other part with a fixed constraint of finite force until a hand takes it again. Returns
        locked. (A light nut hanging on the thread's penalty springs, whose stiffness its small
        mass caps, would tilt until it jams.)"""
        c = self.client
        want = not (held_b and held_k) and self._self_locking and self.state in _IN_THREAD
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
        tip, axis = pose.tip, pose.axis
        theta_prev = self.theta
        # unwrap_angle(theta_prev, clockwise_angle(q_rel)), its twist_angle written out
        qz, qw = pose.q_rel[2], pose.q_rel[3]
        twist = math.pi if qz == 0.0 and qw == 0.0 else wrap_angle(2.0 * math.atan2(qz, qw))
        self.theta = theta = theta_prev + wrap_angle(-twist - theta_prev)
        # axis_tilt(axis) = tilt_angle(q_rel): the axis is that rotation's z
        tilt = math.atan2(math.hypot(axis[0], axis[1]), axis[2])
        rho = math.hypot(tip[0], tip[1])
        self.state, self.theta_e = state, theta_e = next_state(
            g, p, self.state, self.theta_e, rho=rho, pz=tip[2], theta_prev=theta_prev,
            theta=theta, tilt=tilt, radial_force=self._radial_load,
        )
        if state == "free" and tip[2] >= 0.0 and self._lock is None:
            # above the face plane nothing touches: skip the velocities and the wrench
            self._anchor = theta
            self._radial_load = 0.0
            self._last_force_world = self._last_torque_world = (0.0, 0.0, 0.0)
            self._update_diag(pose, 0.0, (0.0, 0.0), 0.0, 0.0)
            return
        held_b, held_k = self._detect_held()
        if self._update_lock(held_b, held_k or math.isinf(self._m_block)):  # fixed: held
            self._last_force_world = self._last_torque_world = (0.0, 0.0, 0.0)
            self._update_diag(pose, 0.0, (0.0, 0.0), 0.0, 0.0)
            return
        v_rel, w_rel = self._relative_velocity(pose)
        m_axial, m_perp, i_eff = self._effective_masses(pose, held_b, held_k)
        # contact_wrench on plain arguments (the fields of Kinematics) and a plain result
        force, torque, f_axial, f_radial, radial_load, f_head, tau_f, axis_torque, e, anchor = (
            _contact_wrench(
                g, p, state, tip, axis, pose.com, theta, theta_e, -w_rel[2], v_rel, w_rel,
                m_axial, m_perp, i_eff, self.dt, self._anchor, self._face_depth_limit,
            )
        )
        self._anchor = anchor
        self._radial_load = radial_load

        # to the world frame (quat_rotate(q_hole, .) written out); the block gets the opposite
        x, y, z, w = pose.q_hole
        vx, vy, vz = force
        tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
        f_w = (vx + w * tx + (y * tz - z * ty), vy + w * ty + (z * tx - x * tz),
               vz + w * tz + (x * ty - y * tx))
        vx, vy, vz = torque
        tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
        t_w = (vx + w * tx + (y * tz - z * ty), vy + w * ty + (z * tx - x * tz),
               vz + w * tz + (x * ty - y * tx))
        pos_b = pose.pos_b
        pb.applyExternalForce(self.bolt_id, -1, f_w, pos_b, pb.WORLD_FRAME, physicsClientId=c)
        pb.applyExternalTorque(self.bolt_id, -1, t_w, pb.WORLD_FRAME, physicsClientId=c)
        if not math.isinf(self._m_block):
            # the opposite force at the same point, so the block also feels the moment of its arm
            neg_f = (-f_w[0], -f_w[1], -f_w[2])
            neg_t = (-t_w[0], -t_w[1], -t_w[2])
            pb.applyExternalForce(self.block_id, -1, neg_f, pos_b, pb.WORLD_FRAME,
                                  physicsClientId=c)
            pb.applyExternalTorque(self.block_id, -1, neg_t, pb.WORLD_FRAME, physicsClientId=c)
        self._last_force_world = f_w
        self._last_torque_world = t_w
        # _update_diag, without the call
        self._diag_raw = (pose, f_axial, f_radial, tau_f, f_head, axis_torque, e, theta, state)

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
        tilt (rad), radial_offset (m), start_turn (which turn of the start flank is under the
        tip: one less each time a counterclockwise turn passes the thread start, the notch)."""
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
            # NaN after a non-finite physics step, which the diagnostics must still report
            "start_turn": (float(ramp_turn(theta, self.geometry.start_angle))
                           if math.isfinite(theta) else math.nan),
        }
