"""The screwing task's two parts, a bolt and a block with a threaded hole, as PyBullet bodies.

Frames (see docs/thread.md):

- Bolt part frame: origin at the centre of the tip, +z along the axis towards the head. The
  threaded shank spans z in [0, thread_length], the head z in [thread_length, thread_length +
  head_height]. The PyBullet base frame of the body is its centre of mass, at
  (0, 0, bolt.com_height) in the part frame with the same axes; `getBasePositionAndOrientation`
  reports that frame.
- Block part frame: the centre of the box. Alone, that is also its centre of mass and PyBullet
  base frame; screwed to a fixture bar (one rigid body, `create_block(fixture=...)`), the centre
  of mass moves towards the bar and `block_part_pose` gives the part frame. The hole frame
  has its origin at the hole entrance on the +z face, at (hole_offset[0], hole_offset[1],
  size[2] / 2), with the block's axes: z points out of the block.
  The hole goes through the block.

PyBullet collision between bolt and block is disabled by `ThreadCoupling` (a block with a hole
is concave); the block's collision shape is a plain box, so other bodies (fingers, table) meet it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pybullet as pb

from skilllang.cell.api import VisualShape

BOLT_COLOR: tuple[int, int, int] = (222, 184, 135)  # wood
# PyBullet clamps a multibody's predicted velocity at 100 (rad/s) before its solver; a thread
# torque on a 20 g bolt (I ~ 5e-7 kg*m^2) predicts far more, so anything above I*100/dt
# (~0.012 N*m at 1/250 s) would be silently lost instead of reaching the grasp and the sensor.
MAX_PART_VELOCITY: float = 1e6
BLOCK_COLOR: tuple[int, int, int] = (196, 60, 50)  # painted construction-set block


@dataclass(frozen=True)
class BoltGeometry:
    """A wooden construction-set bolt: a fully threaded shank under a cylindrical head (SI)."""

    head_radius: float = 0.009  # m
    head_height: float = 0.008  # m
    shank_radius: float = 0.005  # m, thread (major) radius
    thread_length: float = 0.018  # m, shank length below the head, all threaded
    pitch: float = 0.003  # m per turn, right-hand thread
    mass: float = 0.02  # kg

    def __post_init__(self) -> None:
        names = ("head_radius", "head_height", "shank_radius", "thread_length", "pitch", "mass")
        for name in names:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"BoltGeometry.{name} must be a positive number, got {value!r}")
        if self.head_radius <= self.shank_radius:
            raise ValueError(
                f"BoltGeometry.head_radius ({self.head_radius}) must exceed shank_radius "
                f"({self.shank_radius})"
            )
        if self.pitch >= self.thread_length:
            raise ValueError("BoltGeometry.pitch must be shorter than thread_length")

    @property
    def length(self) -> float:
        """Tip to top of the head, m."""
        return self.thread_length + self.head_height

    @property
    def turns(self) -> float:
        """Turns of thread on the shank."""
        return self.thread_length / self.pitch

    @property
    def _volumes(self) -> tuple[float, float]:
        shank = math.pi * self.shank_radius**2 * self.thread_length
        head = math.pi * self.head_radius**2 * self.head_height
        return shank, head

    @property
    def com_height(self) -> float:
        """Height of the centre of mass above the tip (uniform density), m."""
        shank, head = self._volumes
        z_shank = self.thread_length / 2.0
        z_head = self.thread_length + self.head_height / 2.0
        return (shank * z_shank + head * z_head) / (shank + head)

    def inertia(self) -> tuple[float, float, float]:
        """Principal moments of inertia about the centre of mass (x, y transverse; z axial)."""
        shank_v, head_v = self._volumes
        m_s = self.mass * shank_v / (shank_v + head_v)
        m_h = self.mass - m_s
        zc = self.com_height
        d_s = self.thread_length / 2.0 - zc
        d_h = self.thread_length + self.head_height / 2.0 - zc
        i_axial = 0.5 * m_s * self.shank_radius**2 + 0.5 * m_h * self.head_radius**2
        i_s = m_s * (3.0 * self.shank_radius**2 + self.thread_length**2) / 12.0 + m_s * d_s**2
        i_h = m_h * (3.0 * self.head_radius**2 + self.head_height**2) / 12.0 + m_h * d_h**2
        return (i_s + i_h, i_s + i_h, i_axial)


@dataclass(frozen=True)
class BlockGeometry:
    """A construction-set block with one threaded through hole on its +z face (SI)."""

    size: tuple[float, float, float] = (0.06, 0.04, 0.03)  # m, full extents along x, y, z
    hole_radius: float = 0.0053  # m, thread (minor-to-major) bore as seen by the shank
    hole_offset: tuple[float, float] = (0.0, 0.0)  # m, hole centre from the +z face centre
    chamfer: float = 0.0015  # m, 45-degree countersink at the entrance
    mass: float = 0.1  # kg

    def __post_init__(self) -> None:
        if len(self.size) != 3 or not all(math.isfinite(s) and s > 0.0 for s in self.size):
            raise ValueError(f"BlockGeometry.size must be 3 positive lengths, got {self.size!r}")
        for name in ("hole_radius", "mass"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"BlockGeometry.{name} must be a positive number, got {value!r}")
        if not (math.isfinite(self.chamfer) and 0.0 <= self.chamfer < self.size[2]):
            raise ValueError("BlockGeometry.chamfer must be in [0, block thickness)")
        hx, hy = self.hole_offset
        reach = self.hole_radius + self.chamfer
        if abs(hx) + reach > self.size[0] / 2.0 or abs(hy) + reach > self.size[1] / 2.0:
            raise ValueError("BlockGeometry: the hole (with its chamfer) must lie inside the face")

    @property
    def hole_position(self) -> tuple[float, float, float]:
        """Origin of the hole frame in the block frame (the block's axes), m."""
        return (self.hole_offset[0], self.hole_offset[1], self.size[2] / 2.0)

    @property
    def depth(self) -> float:
        """Length of the through hole, m."""
        return self.size[2]

    def face_bounds(self) -> tuple[float, float, float, float]:
        """The +z face as (x_min, x_max, y_min, y_max) in hole-frame coordinates, m."""
        hx, hy = self.hole_offset
        sx, sy = self.size[0] / 2.0, self.size[1] / 2.0
        return (-sx - hx, sx - hx, -sy - hy, sy - hy)


def check_fit(bolt: BoltGeometry, block: BlockGeometry) -> None:
    """Raise ValueError unless the bolt fits the block's hole with positive clearance."""
    if block.hole_radius <= bolt.shank_radius:
        raise ValueError(
            f"hole radius {block.hole_radius} m must exceed the bolt's shank radius "
            f"{bolt.shank_radius} m"
        )
    if bolt.head_radius <= block.hole_radius + block.chamfer:
        raise ValueError("the bolt's head must be wider than the hole and its chamfer")
    if bolt.thread_length > block.depth:
        raise ValueError("the bolt's thread is longer than the block's hole")


def _as_vec(values: Sequence[float], n: int, what: str) -> list[float]:
    out = [float(v) for v in values]
    if len(out) != n or not all(math.isfinite(v) for v in out):
        raise ValueError(f"{what} must be {n} finite numbers, got {values!r}")
    return out


def create_bolt(
    client: int,
    geometry: BoltGeometry,
    position: Sequence[float],
    orientation: Sequence[float] = (0.0, 0.0, 0.0, 1.0),
) -> int:
    """Create the bolt with its PART frame (tip centre, +z to the head) at the given world pose.

    orientation is a quaternion (x, y, z, w). Returns the PyBullet body id."""
    pos = _as_vec(position, 3, "bolt position")
    orn = _as_vec(orientation, 4, "bolt orientation")
    g = geometry
    frames = [[0.0, 0.0, g.thread_length / 2.0], [0.0, 0.0, g.thread_length + g.head_height / 2.0]]
    col = pb.createCollisionShapeArray(
        shapeTypes=[pb.GEOM_CYLINDER, pb.GEOM_CYLINDER],
        radii=[g.shank_radius, g.head_radius],
        lengths=[g.thread_length, g.head_height],
        collisionFramePositions=frames,
        physicsClientId=client,
    )
    rgba = [c / 255.0 for c in BOLT_COLOR] + [1.0]
    vis = pb.createVisualShapeArray(
        shapeTypes=[pb.GEOM_CYLINDER, pb.GEOM_CYLINDER],
        radii=[g.shank_radius, g.head_radius],
        lengths=[g.thread_length, g.head_height],
        visualFramePositions=frames,
        rgbaColors=[rgba, rgba],
        physicsClientId=client,
    )
    body = pb.createMultiBody(
        baseMass=g.mass,
        baseCollisionShapeIndex=col,
        baseVisualShapeIndex=vis,
        basePosition=pos,
        baseOrientation=orn,
        baseInertialFramePosition=[0.0, 0.0, g.com_height],
        physicsClientId=client,
    )
    # PyBullet takes a compound shape's inertia from its bounding box; use the true cylinders.
    pb.changeDynamics(
        body, -1, localInertiaDiagonal=list(g.inertia()), maxJointVelocity=MAX_PART_VELOCITY,
        physicsClientId=client,
    )
    return body


@dataclass(frozen=True)
class Fixture:
    """A bar the block is screwed to, made one rigid body with it (SI, in the block frame)."""

    center: tuple[float, float, float]  # m, the bar's centre
    half_extents: tuple[float, float, float]  # m
    mass: float  # kg


def _box_inertia(mass: float, half: Sequence[float]) -> np.ndarray:
    hx, hy, hz = (2.0 * h for h in half)
    return mass / 12.0 * np.array([hy * hy + hz * hz, hx * hx + hz * hz, hx * hx + hy * hy])


def create_block(
    client: int,
    geometry: BlockGeometry,
    position: Sequence[float],
    orientation: Sequence[float] = (0.0, 0.0, 0.0, 1.0),
    fixed: bool = False,
    fixture: Fixture | None = None,
) -> int:
    """Create the block with its part frame (box centre) at the given world pose.

    fixed=True makes it a static body (mass 0). With a `fixture`, the bar is part of the same
    rigid body: the solver then has no block-to-bar constraint to iterate (two fixed constraints
    in series, hand-bar and bar-block, never converged and cost all 50 solver iterations every
    physics step). Returns the PyBullet body id."""
    pos = _as_vec(position, 3, "block position")
    orn = _as_vec(orientation, 4, "block orientation")
    half = [s / 2.0 for s in geometry.size]
    verts, tris = block_mesh(geometry)
    if fixture is not None:  # a body with a visual shape is drawn by it alone (--gui)
        bar_v, bar_t = box_mesh(fixture.center, fixture.half_extents)
        verts, tris = np.vstack([verts, bar_v]), np.vstack([tris, bar_t + len(verts)])
    mass = 0.0 if fixed else geometry.mass
    com = np.zeros(3)
    if fixture is None:
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=client)
    else:
        col = pb.createCollisionShapeArray(
            [pb.GEOM_BOX, pb.GEOM_BOX], halfExtents=[half, list(fixture.half_extents)],
            collisionFramePositions=[[0.0, 0.0, 0.0], list(fixture.center)],
            physicsClientId=client)
        if not fixed:
            bar = np.array(fixture.center)
            mass = geometry.mass + fixture.mass
            com = fixture.mass * bar / mass
    # The visual is placed in the link frame (the box centre), like the collision shapes.
    vis = pb.createVisualShape(pb.GEOM_MESH, vertices=verts.tolist(),
                               indices=tris.reshape(-1).tolist(),
                               rgbaColor=[c / 255.0 for c in BLOCK_COLOR] + [1.0],
                               physicsClientId=client)
    body = pb.createMultiBody(
        baseMass=mass,
        baseCollisionShapeIndex=col,
        baseVisualShapeIndex=vis,
        basePosition=pos,
        baseOrientation=orn,
        baseInertialFramePosition=com.tolist(),
        physicsClientId=client,
    )
    if fixture is not None and not fixed:
        # PyBullet takes a compound's inertia from its bounding box; the two boxes' own, about
        # the common centre of mass (parallel axes). An approximation: PyBullet's inertia is
        # diagonal in the part's axes, so the yz product (4.7e-5 kg m^2, the bar sits beside
        # and below the block) is left out; the principal axes are 9.6 deg off about x.
        inertia = np.zeros(3)
        for m, c, h in ((geometry.mass, np.zeros(3), half),
                        (fixture.mass, np.array(fixture.center), fixture.half_extents)):
            d = c - com
            inertia += _box_inertia(m, h) + m * (d @ d - d * d)
        pb.changeDynamics(body, -1, localInertiaDiagonal=inertia.tolist(), physicsClientId=client)
    pb.changeDynamics(body, -1, maxJointVelocity=MAX_PART_VELOCITY, physicsClientId=client)
    return body


def block_part_pose(
    client: int, body: int
) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    """World pose of the block's part frame (box centre), from PyBullet's centre-of-mass pose."""
    com, orn = pb.getBasePositionAndOrientation(body, physicsClientId=client)
    local = pb.getDynamicsInfo(body, -1, physicsClientId=client)[3]
    m = pb.getMatrixFromQuaternion(orn)
    centre = tuple(com[i] - (m[3 * i] * local[0] + m[3 * i + 1] * local[1]
                             + m[3 * i + 2] * local[2]) for i in range(3))
    return centre, tuple(orn)  # type: ignore[return-value]


def bolt_part_pose(
    client: int, body: int, geometry: BoltGeometry
) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    """World pose of the bolt's part frame (tip centre), from PyBullet's centre-of-mass pose."""
    com, orn = pb.getBasePositionAndOrientation(body, physicsClientId=client)
    axis = pb.getMatrixFromQuaternion(orn)  # row-major 3x3
    h = geometry.com_height
    tip = (com[0] - axis[2] * h, com[1] - axis[5] * h, com[2] - axis[8] * h)
    return tip, tuple(orn)  # type: ignore[return-value]


def _ring_angles(geometry: BlockGeometry, segments: int) -> list[float]:
    """Uniform angles around the hole plus the four face-corner directions, sorted."""
    x0, x1, y0, y1 = geometry.face_bounds()
    box = ((x1, y1), (x0, y1), (x0, y0), (x1, y0))
    corners = [math.atan2(y, x) % (2 * math.pi) for x, y in box]
    uniform = [2 * math.pi * i / segments for i in range(segments)]
    return sorted(set(uniform) | set(corners))


def _ray_to_rect(angle: float, bounds: tuple[float, float, float, float]) -> tuple[float, float]:
    x0, x1, y0, y1 = bounds
    dx, dy = math.cos(angle), math.sin(angle)
    ts = []
    if dx > 1e-12:
        ts.append(x1 / dx)
    if dx < -1e-12:
        ts.append(x0 / dx)
    if dy > 1e-12:
        ts.append(y1 / dy)
    if dy < -1e-12:
        ts.append(y0 / dy)
    t = min(ts)
    return dx * t, dy * t


def box_mesh(center: Sequence[float], half: Sequence[float]
             ) -> tuple[np.ndarray, np.ndarray]:
    """A box as 8 vertices and 12 triangles, counter-clockwise seen from outside."""
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    verts = np.asarray(center, float) + signs * np.asarray(half, float)
    # vertex index = 4 * (x > 0) + 2 * (y > 0) + (z > 0); two triangles per face
    tris = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5],  # -x, +x
                     [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6],  # -y, +y
                     [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]],  # -z, +z
                    dtype=np.int32)
    return verts, tris


def block_mesh(geometry: BlockGeometry, segments: int = 32) -> tuple[np.ndarray, np.ndarray]:
    """A triangle mesh of the block with its through hole, in the block frame (for drawing).

    Returns (vertices (n, 3), triangles (m, 3) int32), counter-clockwise seen from outside."""
    bounds = geometry.face_bounds()
    hx, hy, top = geometry.hole_position
    bottom = -geometry.size[2] / 2.0
    angles = _ring_angles(geometry, segments)
    r = geometry.hole_radius
    verts: list[tuple[float, float, float]] = []
    tris: list[tuple[int, int, int]] = []
    n = len(angles)
    # per angle: hole rim top, face boundary top, hole rim bottom, face boundary bottom
    for a in angles:
        ox, oy = _ray_to_rect(a, bounds)
        cx, cy = hx + r * math.cos(a), hy + r * math.sin(a)
        ex, ey = hx + ox, hy + oy
        verts += [(cx, cy, top), (ex, ey, top), (cx, cy, bottom), (ex, ey, bottom)]
    for i in range(n):
        j = (i + 1) % n
        a0, b0, c0, d0 = 4 * i, 4 * i + 1, 4 * i + 2, 4 * i + 3
        a1, b1, c1, d1 = 4 * j, 4 * j + 1, 4 * j + 2, 4 * j + 3
        tris += [(a0, b0, b1), (a0, b1, a1)]  # top face, normal +z
        tris += [(c0, d1, d0), (c0, c1, d1)]  # bottom face, normal -z
        tris += [(a0, a1, c1), (a0, c1, c0)]  # hole wall, normal towards the axis
        tris += [(b0, d0, d1), (b0, d1, b1)]  # outer side, normal outwards
    return np.asarray(verts, dtype=float), np.asarray(tris, dtype=np.int32)


def bolt_visual_shapes(geometry: BoltGeometry, name: str = "parts/bolt") -> list[VisualShape]:
    """How to draw the bolt; offsets are from its PyBullet base frame (the centre of mass)."""
    g = geometry
    zc = g.com_height
    return [
        VisualShape(
            name=f"{name}/shank",
            kind="cylinder",
            size=(g.shank_radius, g.thread_length),
            color=BOLT_COLOR,
            offset=np.array([0.0, 0.0, g.thread_length / 2.0 - zc]),
        ),
        VisualShape(
            name=f"{name}/head",
            kind="cylinder",
            size=(g.head_radius, g.head_height),
            color=BOLT_COLOR,
            offset=np.array([0.0, 0.0, g.thread_length + g.head_height / 2.0 - zc]),
        ),
    ]


def block_visual_shapes(geometry: BlockGeometry, name: str = "parts/block",
                        offset: Sequence[float] = (0.0, 0.0, 0.0)) -> list[VisualShape]:
    """How to draw the block: a mesh with its hole, `offset` being the box centre in the body's
    centre-of-mass frame (zero for a block alone)."""
    verts, tris = block_mesh(geometry)
    return [
        VisualShape(
            name=name,
            kind="mesh",
            size=tuple(float(s) / 2.0 for s in geometry.size),
            color=BLOCK_COLOR,
            vertices=verts,
            triangles=tris,
            offset=np.array(offset, dtype=float),
        )
    ]
