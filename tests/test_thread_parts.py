"""The bolt and the block as PyBullet bodies: frames, mass properties, mesh, input checks."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pybullet as pb
import pytest

from skilllang.cell.parts import (
    BlockGeometry,
    BoltGeometry,
    block_mesh,
    block_visual_shapes,
    bolt_part_pose,
    bolt_visual_shapes,
    box_mesh,
    check_fit,
    create_block,
    create_bolt,
)


@pytest.fixture
def client():
    c = pb.connect(pb.DIRECT)
    yield c
    pb.disconnect(c)


def test_bolt_centre_of_mass_and_inertia_of_two_cylinders():
    g = BoltGeometry(head_radius=0.01, head_height=0.01, shank_radius=0.005, thread_length=0.02,
                     pitch=0.003, mass=0.03)
    # shank volume pi*25e-6*0.02 = pi*5e-7, head pi*1e-4*0.01 = pi*1e-6: masses 0.01 and 0.02
    assert g.com_height == pytest.approx((0.01 * 0.01 + 0.02 * 0.025) / 0.03)
    ix, iy, iz = g.inertia()
    assert iz == pytest.approx(0.5 * 0.01 * 0.005**2 + 0.5 * 0.02 * 0.01**2)
    zc = g.com_height
    i_s = 0.01 * (3 * 0.005**2 + 0.02**2) / 12 + 0.01 * (0.01 - zc) ** 2
    i_h = 0.02 * (3 * 0.01**2 + 0.01**2) / 12 + 0.02 * (0.025 - zc) ** 2
    assert ix == iy == pytest.approx(i_s + i_h)
    assert g.turns == pytest.approx(0.02 / 0.003)


def test_create_bolt_places_its_part_frame_and_true_inertia(client):
    g = BoltGeometry()
    q = pb.getQuaternionFromEuler([math.pi, 0.0, 0.3])  # head down, as a hand holds it
    body = create_bolt(client, g, (0.1, 0.2, 0.3), q)
    tip, orn = bolt_part_pose(client, body, g)
    assert tip == pytest.approx((0.1, 0.2, 0.3), abs=1e-12)
    com = pb.getBasePositionAndOrientation(body, physicsClientId=client)[0]
    assert com[2] == pytest.approx(0.3 - g.com_height)  # +z of the part points down here
    info = pb.getDynamicsInfo(body, -1, physicsClientId=client)
    assert info[0] == pytest.approx(g.mass)
    assert info[2] == pytest.approx(g.inertia(), rel=1e-6)


def test_create_block_puts_the_hole_frame_on_the_top_face(client):
    g = BlockGeometry(hole_offset=(0.01, -0.005))
    body = create_block(client, g, (0.0, 0.0, 0.5), fixed=True)
    assert pb.getDynamicsInfo(body, -1, physicsClientId=client)[0] == 0.0
    assert g.hole_position == (0.01, -0.005, g.size[2] / 2)
    x0, x1, y0, y1 = g.face_bounds()
    assert (x0, x1, y0, y1) == pytest.approx((-0.04, 0.02, -0.015, 0.025))
    aabb = pb.getAABB(body, physicsClientId=client)
    assert aabb[1][2] == pytest.approx(0.5 + g.size[2] / 2, abs=1e-3)


def test_block_mesh_is_closed_and_has_the_hole():
    g = BlockGeometry()
    verts, tris = block_mesh(g, segments=24)
    edges = Counter()
    for a, b, c in tris:
        for e in ((a, b), (b, c), (c, a)):
            edges[tuple(sorted(e))] += 1
    assert set(edges.values()) == {2}  # every edge shared by two triangles: watertight
    # oriented consistently: each directed edge appears once
    pairs = ((a, b) for t in tris for a, b in zip(t, np.roll(t, -1), strict=True))
    directed = Counter((int(a), int(b)) for a, b in pairs)
    assert max(directed.values()) == 1
    r = np.hypot(verts[:, 0] - g.hole_offset[0], verts[:, 1] - g.hole_offset[1])
    assert r.min() == pytest.approx(g.hole_radius)
    # the enclosed volume is the box minus the (polygonal) hole
    v = verts[tris]
    volume = np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0
    n = len({round(math.atan2(y, x), 9) for x, y in verts[::4, :2]})
    hole = 0.5 * n * g.hole_radius**2 * math.sin(2 * math.pi / n) * g.size[2]
    assert volume == pytest.approx(np.prod(g.size) - hole, rel=0.02)


def test_box_mesh_is_closed_outward_and_has_the_box_volume() -> None:
    """The fixture bar drawn in the PyBullet GUI (a body with a visual shape shows only it)."""
    verts, tris = box_mesh((0.01, -0.02, 0.03), (0.015, 0.08, 0.006))
    assert verts.min(axis=0) == pytest.approx([-0.005, -0.1, 0.024])
    assert verts.max(axis=0) == pytest.approx([0.025, 0.06, 0.036])
    directed = Counter((int(a), int(b)) for t in tris for a, b in zip(t, np.roll(t, -1),
                                                                         strict=True))
    assert set(directed.values()) == {1} and all((b, a) in directed for a, b in directed)
    v = verts[tris]  # positive signed volume: counter-clockwise seen from outside
    volume = np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0
    assert volume == pytest.approx(0.03 * 0.16 * 0.012)


def test_visual_shapes_offsets_are_from_the_centre_of_mass():
    g = BoltGeometry()
    shank, head = bolt_visual_shapes(g)
    assert shank.name == "parts/bolt/shank" and head.kind == "cylinder"
    assert shank.offset[2] == pytest.approx(g.thread_length / 2 - g.com_height)
    assert head.offset[2] - shank.offset[2] == pytest.approx((g.thread_length + g.head_height) / 2)
    (block,) = block_visual_shapes(BlockGeometry())
    assert block.kind == "mesh" and block.vertices is not None and block.triangles is not None


def test_bad_geometry_is_rejected_with_clear_errors():
    with pytest.raises(ValueError, match="shank_radius"):
        BoltGeometry(shank_radius=-0.001)
    with pytest.raises(ValueError, match="head_radius"):
        BoltGeometry(head_radius=0.004)
    with pytest.raises(ValueError, match="inside the face"):
        BlockGeometry(hole_offset=(0.03, 0.0))
    with pytest.raises(ValueError, match="must exceed"):
        check_fit(BoltGeometry(), BlockGeometry(hole_radius=0.004))
    with pytest.raises(ValueError, match="longer than"):
        check_fit(BoltGeometry(thread_length=0.05), BlockGeometry())
    with pytest.raises(ValueError, match="3 finite numbers"):
        create_bolt(0, BoltGeometry(), (0.0, 0.0))


def test_a_held_bolt_passes_a_large_torque_on_to_its_holder(client):
    # PyBullet's default velocity clamp would drop all but I*100/dt (~0.01 N*m) of it
    pb.setGravity(0, 0, 0, physicsClientId=client)
    g = BoltGeometry()
    body = create_bolt(client, g, (0.0, 0.0, 0.5))
    com = pb.getBasePositionAndOrientation(body, physicsClientId=client)[0]
    hold = pb.createConstraint(body, -1, -1, -1, pb.JOINT_FIXED, [0, 0, 0], [0, 0, 0], com,
                               physicsClientId=client)
    pb.changeConstraint(hold, maxForce=100.0, physicsClientId=client)
    for _ in range(20):
        pb.applyExternalTorque(body, -1, [0.0, 0.0, 1.5], pb.WORLD_FRAME, physicsClientId=client)
        pb.stepSimulation(physicsClientId=client)
    held_torque = pb.getConstraintState(hold, physicsClientId=client)[5]
    assert abs(held_torque) == pytest.approx(1.5, rel=1e-3)
