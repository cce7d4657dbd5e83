"""The scenes of the cell's tasks: the parts, which hand holds what, and the start poses."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pybullet as pb

from skilllang.cell.api import VisualShape
from skilllang.cell.arm import SimArm
from skilllang.cell.frames import matrix_to_quat, rot_x, rot_y, rot_z
from skilllang.cell.parts import (
    BlockGeometry,
    BoltGeometry,
    Fixture,
    block_visual_shapes,
    bolt_visual_shapes,
    create_block,
    create_bolt,
)
from skilllang.cell.scenario import Uncertainties

WORK = np.array([0.22, 0.0, 0.20])  # m: the rendezvous point (hole entrance / ledge below it)
R_DOWN = rot_x(np.pi)  # tool A down, N along world x
R_DOWN_ACROSS = rot_x(np.pi) @ rot_z(np.pi / 2)  # tool A down, O along world x
FIXTURE_MASS = 0.08  # kg: the fixture bar, one rigid body with the block screwed to it
FIXTURE_GRIP = 200.0  # N: the nut-hand clamps the fixture; grip_force_n is for bolt and ledge
METAL = (150, 155, 165)
WOOD = (222, 184, 135)


@dataclass
class Scene:
    """What a scene builder made: bodies, grasps to make at reset, drawing data."""

    task: str
    parts: dict[str, int] = field(default_factory=dict)  # part name -> body id
    holds: dict[str, str] = field(default_factory=dict)  # arm -> part grasped at reset
    widths: dict[str, float] = field(default_factory=dict)  # part -> half width across the jaws
    grip: dict[str, float] = field(default_factory=dict)  # part -> grasp limit, N (else drawn)
    shapes: list[VisualShape] = field(default_factory=list)
    shape_body: dict[str, int] = field(default_factory=dict)  # shape name -> body id
    closed_chain: bool = False
    coupling: Any | None = None
    bolt: BoltGeometry | None = None
    block: BlockGeometry | None = None
    nominal: dict[str, float] = field(default_factory=dict)  # documented scene numbers

    def add_shapes(self, body: int, shapes: list[VisualShape]) -> None:
        self.shapes.extend(shapes)
        self.shape_body.update({s.name: body for s in shapes})


def _box_body(client: int, half: np.ndarray, pos: np.ndarray, mass: float,
              friction: float = 0.5) -> int:
    col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half.tolist(), physicsClientId=client)
    body = pb.createMultiBody(mass, col, -1, pos.tolist(), physicsClientId=client)
    pb.changeDynamics(body, -1, lateralFriction=friction, physicsClientId=client)
    return body


def _compound_body(client: int, boxes: list[tuple[np.ndarray, np.ndarray]], pos: np.ndarray,
                   mass: float, friction: float = 1.0) -> int:
    """A rigid body made of boxes (centre, half extents) in its frame; COM at the frame origin."""
    col = pb.createCollisionShapeArray(
        [pb.GEOM_BOX] * len(boxes), halfExtents=[h.tolist() for _, h in boxes],
        collisionFramePositions=[c.tolist() for c, _ in boxes], physicsClientId=client)
    body = pb.createMultiBody(mass, col, -1, pos.tolist(), physicsClientId=client)
    pb.changeDynamics(body, -1, lateralFriction=friction, physicsClientId=client)
    return body


def _box_shapes(name: str, boxes: list[tuple[np.ndarray, np.ndarray]],
                color: tuple[int, int, int]) -> list[VisualShape]:
    return [VisualShape(name=f"{name}/{i}" if len(boxes) > 1 else name, kind="box",
                        size=tuple(float(v) for v in h), color=color, offset=c.copy())
            for i, (c, h) in enumerate(boxes)]


def no_collision(client: int, a: int, links_a: list[int], b: int, links_b: list[int]) -> None:
    for la in links_a:
        for lb in links_b:
            pb.setCollisionFilterPair(a, b, la, lb, 0, physicsClientId=client)


SEEDS = [np.zeros(6), np.array([0, 0, 0, 0, 0, np.pi / 2]), np.array([0, 0, 0, 0, 0, -np.pi / 2])]


def _place_arm(arm: SimArm, position: np.ndarray, rotation: np.ndarray,
               seeds: list[np.ndarray] = SEEDS) -> None:
    """Put the arm at a start pose, trying a few IK seeds (wrist roll 0, +-90 deg)."""
    best: tuple[float, np.ndarray] | None = None
    for seed in seeds:
        residual = arm.place(position, rotation, seed)
        within = bool(np.all(arm.last_target >= arm.lower) and np.all(arm.last_target <= arm.upper))
        if within and (best is None or residual < best[0]):
            best = (residual, arm.last_target.copy())
        if within and residual < 1e-6:
            break
    if best is None:
        raise RuntimeError(f"{arm.mount.name}: no start pose within the joint limits")
    residual = arm.place(position, rotation, best[1])
    if residual > 1e-4:
        raise RuntimeError(f"{arm.mount.name}: start pose out of reach (IK residual "
                           f"{residual * 1000:.2f} mm at {np.round(position, 3).tolist()})")


def build_screw(client: int, arms: dict[str, SimArm], unc: Uncertainties,
                p: dict[str, float]) -> Scene:
    """Seed 001's screwing scene: the bolt-hand holds the bolt by its head over the hole; the
    block is screwed to a fixture bar whose far end the nut-hand holds (both hands face down)."""
    scene = Scene(task="screw", bolt=BoltGeometry(), block=BlockGeometry())
    bolt_g, block_g = scene.bolt, scene.block
    assert bolt_g is not None and block_g is not None
    bar_half = np.array([0.015, 0.08, 0.006])
    block_top = WORK[2]
    bar_center = np.array([WORK[0], WORK[1] + 0.05, block_top - block_g.size[2] - bar_half[2]])
    nut_tcp = bar_center + np.array([0.0, 0.06, 0.0])
    grip_z = bolt_g.thread_length + bolt_g.head_height - 0.002  # grasp 2 mm below the head top
    start = 1e-3 * p["bolt_start_height_mm"]
    bolt_tcp = WORK + np.array([0.0, 0.0, start + grip_z])
    _place_arm(arms["nut_hand"], nut_tcp, R_DOWN_ACROSS)
    _place_arm(arms["bolt_hand"], bolt_tcp, R_DOWN)

    # Block position error: the fixture sits off its nominal place in the nut-hand's jaws.
    shift = np.array([unc.block_offset[0], unc.block_offset[1], 0.0])
    hole = np.array(block_g.hole_position)
    block_center = WORK + shift - hole
    bar_in_block = bar_center + shift - block_center
    fixture = Fixture(tuple(bar_in_block.tolist()), tuple(bar_half.tolist()), FIXTURE_MASS)
    block = create_block(client, block_g, block_center.tolist(), fixture=fixture)
    com = np.array(pb.getDynamicsInfo(block, -1, physicsClientId=client)[3])
    bolt = _grasped_bolt(client, arms["bolt_hand"], unc, bolt_g, grip_z)
    # The block and its fixture bar are one part; the nut-hand holds it by the bar.
    scene.parts.update(bolt=bolt, block=block)
    scene.holds.update(bolt_hand="bolt", nut_hand="block")
    scene.grip["block"] = FIXTURE_GRIP  # a fixture is clamped, not held by friction
    scene.widths.update(bolt=bolt_g.head_radius, block=float(bar_half[0]))
    for arm_name, part in (("bolt_hand", bolt), ("nut_hand", block)):
        arm = arms[arm_name]
        no_collision(client, arm.body, arm.gripper_links, part, [-1])
    scene.add_shapes(bolt, bolt_visual_shapes(bolt_g))
    scene.add_shapes(block, block_visual_shapes(block_g, offset=-com))
    scene.add_shapes(block, _box_shapes("parts/fixture", [(bar_in_block - com, bar_half)], METAL))
    scene.coupling = _thread_coupling(client, bolt, block, bolt_g, block_g)
    scene.nominal.update(hole_x=WORK[0], hole_y=WORK[1], hole_z=WORK[2], pitch=bolt_g.pitch)
    return scene


def _grasped_bolt(client: int, arm: SimArm, unc: Uncertainties, bolt_g: BoltGeometry,
                  grip_z: float) -> int:
    """The bolt in the jaws of `arm`: part frame at the tip, +z to the head = tool -z;
    off-centre and oblique per draw, and turned clockwise (about tool +z) by the notch angle
    past the thread start."""
    tb_p, tb_r = arm.tool_pose()
    tilt = rot_x(float(unc.grasp_tilt[0])) @ rot_y(float(unc.grasp_tilt[1]))
    r_tool_part = tilt @ rot_z(unc.notch_angle) @ rot_x(np.pi)
    tip_tool = tilt @ np.array([0.0, 0.0, grip_z]) + np.array([*unc.grasp_offset, 0.0])
    return create_bolt(client, bolt_g, (tb_p + tb_r @ tip_tool).tolist(),
                       matrix_to_quat(tb_r @ r_tool_part).tolist())


# Screwing with both hands: the thread axis lies along world y between the hands, which meet
# at the rendezvous point facing each other (a hanging arm cannot face up). With a tool's N
# up, its wrist (joint 6) is near the middle of its range.
BOTH_HOLE = np.array([0.22, 0.0, 0.30])  # m: the nut's hole entrance
R_BOLT_SIDE = rot_x(-np.pi / 2) @ rot_z(-np.pi / 2)  # tool A along +y (to the nut), N up
R_NUT_SIDE = rot_x(np.pi / 2) @ rot_z(np.pi / 2)  # tool A along -y (to the bolt), N up
# The nut-hand starts turned 90 deg counterclockwise (the nut itself not), so that its wrist
# has 240 deg to go and its re-grasps fall between the bolt-hand's.
NUT_WRIST_START = -np.pi / 2
# IK seeds near the start poses found by a search (joint 4 in the middle of its range).
BOTH_SEEDS = {"bolt_hand": [np.array([0.25, 0.23, -0.22, -1.81, -1.57, 0.0])],
              "nut_hand": [np.array([0.97, 0.23, -0.27, 0.6, -1.54, NUT_WRIST_START])]}
NUT_FACE_AHEAD = 0.004  # m: the nut's face this far ahead of the nut-hand's tool centre point
# (its fingertips, 3 mm ahead, stay behind the face the bolt head seats on)


def build_screw_both(client: int, arms: dict[str, SimArm], unc: Uncertainties,
                     p: dict[str, float]) -> Scene:
    """Seed 001's screwing with both hands: the bolt-hand holds the bolt, the nut-hand a nut
    (a small block with the threaded hole), facing each other across the rendezvous point;
    both can turn about the common axis."""
    nut_g = BlockGeometry(size=(0.03, 0.03, 0.02), mass=0.03)
    scene = Scene(task="screw_both", bolt=BoltGeometry(), block=nut_g)
    bolt_g = scene.bolt
    assert bolt_g is not None
    a_nut = R_NUT_SIDE[:, 2]
    _place_arm(arms["nut_hand"], BOTH_HOLE - NUT_FACE_AHEAD * a_nut,
               R_NUT_SIDE @ rot_z(NUT_WRIST_START), BOTH_SEEDS["nut_hand"] + SEEDS)
    grip_z = bolt_g.thread_length + bolt_g.head_height - 0.002  # grasp 2 mm below the head top
    start = 1e-3 * p["bolt_start_height_mm"]
    a_bolt = R_BOLT_SIDE[:, 2]
    _place_arm(arms["bolt_hand"], BOTH_HOLE - (start + grip_z) * a_bolt, R_BOLT_SIDE,
               BOTH_SEEDS["bolt_hand"] + SEEDS)
    # Block position error: the nut sits off its nominal place in the nut-hand's jaws (tool N, O).
    n_r = arms["nut_hand"].tool_pose()[1] @ rot_z(-NUT_WRIST_START)
    shift = n_r @ np.array([unc.block_offset[0], unc.block_offset[1], 0.0])
    hole = np.array(nut_g.hole_position)
    # the nut's frame: +z (out of the hole's entrance) along the nut-hand's A, to the bolt; x up
    nut_center = BOTH_HOLE + shift - n_r @ hole
    nut = create_block(client, nut_g, nut_center.tolist(), matrix_to_quat(n_r).tolist())
    bolt = _grasped_bolt(client, arms["bolt_hand"], unc, bolt_g, grip_z)
    scene.parts.update(bolt=bolt, block=nut)
    scene.holds.update(bolt_hand="bolt", nut_hand="block")
    scene.widths.update(bolt=bolt_g.head_radius, block=nut_g.size[1] / 2.0)  # a square nut
    for arm_name, part in (("bolt_hand", bolt), ("nut_hand", nut)):
        arm = arms[arm_name]
        no_collision(client, arm.body, arm.gripper_links, part, [-1])
    scene.add_shapes(bolt, bolt_visual_shapes(bolt_g))
    scene.add_shapes(nut, block_visual_shapes(nut_g))
    scene.coupling = _thread_coupling(client, bolt, nut, bolt_g, nut_g)
    scene.nominal.update(hole_x=BOTH_HOLE[0], hole_y=BOTH_HOLE[1], hole_z=BOTH_HOLE[2],
                         pitch=bolt_g.pitch)
    return scene


def _thread_coupling(client: int, bolt: int, block: int, bolt_g: BoltGeometry,
                     block_g: BlockGeometry) -> Any | None:
    """The threaded contact of skilllang.cell.thread, when that module is present."""
    try:
        from skilllang.cell.thread import ThreadCoupling
    except ImportError:
        return None
    return ThreadCoupling(client, bolt, block, bolt_g, block_g)


LEDGE_HALF = np.array([0.015, 0.13, 0.01])  # m: a wooden ledge along world y
GRASP_Y = 0.10  # m: each hand holds the ledge this far from its centre


def _two_arm_start(arms: dict[str, SimArm], center: np.ndarray) -> None:
    _place_arm(arms["bolt_hand"], center + np.array([0.0, -GRASP_Y, 0.0]), R_DOWN_ACROSS)
    _place_arm(arms["nut_hand"], center + np.array([0.0, GRASP_Y, 0.0]), R_DOWN_ACROSS)


def _ledge(client: int, scene: Scene, arms: dict[str, SimArm], center: np.ndarray,
           boxes: list[tuple[np.ndarray, np.ndarray]], mass: float) -> int:
    ledge = _compound_body(client, boxes, center, mass)
    scene.parts["ledge"] = ledge
    scene.holds.update(bolt_hand="ledge", nut_hand="ledge")
    scene.widths["ledge"] = float(LEDGE_HALF[0])
    scene.closed_chain = True
    for arm in arms.values():
        no_collision(client, arm.body, arm.gripper_links, ledge, [-1])
    scene.add_shapes(ledge, _box_shapes("parts/ledge", boxes, WOOD))
    return ledge


def build_transport(client: int, arms: dict[str, SimArm], unc: Uncertainties,
                    p: dict[str, float]) -> Scene:
    """Seed 000's transport: one rigid ledge in both hands, a closed kinematic chain."""
    scene = Scene(task="transport")
    center = WORK + np.array([0.0, 0.0, 0.02])
    _two_arm_start(arms, center)
    _ledge(client, scene, arms, center, [(np.zeros(3), LEDGE_HALF)], p["ledge_mass_kg"])
    return scene


def build_grind(client: int, arms: dict[str, SimArm], unc: Uncertainties,
                p: dict[str, float]) -> Scene:
    """Seed 000's grinding: the ledge held by both hands above a metal bar lying along x."""
    scene = Scene(task="grind")
    center = WORK + np.array([0.0, 0.0, 0.02])
    _two_arm_start(arms, center)
    _ledge(client, scene, arms, center, [(np.zeros(3), LEDGE_HALF)], p["ledge_mass_kg"])
    bar_half = np.array([0.12, 0.01, 0.01])
    top = center[2] - LEDGE_HALF[2] - 1e-3 * p["ledge_start_height_mm"]
    bar_pos = np.array([center[0] + unc.block_offset[0], center[1] + unc.block_offset[1],
                        top - bar_half[2]])
    bar = _box_body(client, bar_half, bar_pos, 0.0, friction=p["bar_friction"])
    scene.parts["bar"] = bar
    scene.add_shapes(bar, _box_shapes("parts/bar", [(np.zeros(3), bar_half)], METAL))
    scene.nominal.update(bar_top=top)
    return scene


def build_hole_search(client: int, arms: dict[str, SimArm], unc: Uncertainties,
                      p: dict[str, float]) -> Scene:
    """Seed 000's hole search: a square hole in the ledge's middle over a bolt standing up."""
    scene = Scene(task="hole_search")
    center = WORK + np.array([0.0, 0.0, 0.02])
    _two_arm_start(arms, center)
    h = 0.006  # m, half side of the square hole
    hx, hy, hz = LEDGE_HALF
    end = (hy - h) / 2
    boxes = [
        (np.array([0.0, -(h + end), 0.0]), np.array([hx, end, hz])),
        (np.array([0.0, h + end, 0.0]), np.array([hx, end, hz])),
        (np.array([-(h + (hx - h) / 2), 0.0, 0.0]), np.array([(hx - h) / 2, h, hz])),
        (np.array([h + (hx - h) / 2, 0.0, 0.0]), np.array([(hx - h) / 2, h, hz])),
    ]
    _ledge(client, scene, arms, center, boxes, p["ledge_mass_kg"])
    peg_r, peg_h = 0.0045, 0.04
    top = center[2] - hz - 1e-3 * p["ledge_start_height_mm"]
    peg_pos = np.array([center[0] + unc.block_offset[0], center[1] + unc.block_offset[1],
                        top - peg_h / 2])
    col = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=peg_r, height=peg_h,
                                  physicsClientId=client)
    peg = pb.createMultiBody(0.0, col, -1, peg_pos.tolist(), physicsClientId=client)
    scene.parts["peg"] = peg
    scene.add_shapes(peg, [VisualShape("parts/peg", "cylinder", (peg_r, peg_h), WOOD)])
    scene.nominal.update(peg_top=top, hole_half_side=h, peg_radius=peg_r)
    return scene


def build_slot(client: int, arms: dict[str, SimArm], unc: Uncertainties,
               p: dict[str, float]) -> Scene:
    """Seed 000's slot insertion: the ledge carries a block into a tight slot along x."""
    scene = Scene(task="slot")
    center = WORK + np.array([0.0, 0.0, 0.02])
    _two_arm_start(arms, center)
    blk = np.array([0.01, 0.01, 0.015])
    boxes = [(np.zeros(3), LEDGE_HALF),
             (np.array([0.0, 0.0, -LEDGE_HALF[2] - blk[2]]), blk)]
    _ledge(client, scene, arms, center, boxes, p["ledge_mass_kg"])
    bottom = center[2] - LEDGE_HALF[2] - 2 * blk[2]
    top = bottom - 1e-3 * p["ledge_start_height_mm"]
    gap = blk[1] + 0.5e-3 * p["slot_clearance_mm"]
    wall = np.array([0.06, 0.01, 0.015])
    off = np.array([unc.block_offset[0], unc.block_offset[1], 0.0])
    walls = []
    for side in (-1.0, 1.0):
        pos = np.array([center[0] + 0.04, center[1] + side * (gap + wall[1]), top - wall[2]])
        walls.append(_box_body(client, wall, pos + off, 0.0, friction=0.3))
    floor_half = np.array([0.06, gap + 2 * wall[1], 0.005])
    floor = _box_body(client, floor_half, np.array([center[0] + 0.04, center[1],
                                                    top - 2 * wall[2] - 0.005]) + off, 0.0)
    for i, b in enumerate(walls):
        scene.parts[f"slot_wall{i}"] = b
        scene.add_shapes(b, _box_shapes(f"parts/slot_wall{i}", [(np.zeros(3), wall)], METAL))
    scene.parts["slot_floor"] = floor
    scene.add_shapes(floor, _box_shapes("parts/slot_floor", [(np.zeros(3), floor_half)], METAL))
    scene.nominal.update(slot_top=top, slot_gap=2 * gap, slot_y=center[1] + off[1])
    return scene


BUILDERS: dict[str, Callable[[int, dict[str, SimArm], Uncertainties, dict[str, float]], Scene]] = {
    "screw": build_screw,
    "screw_both": build_screw_both,
    "transport": build_transport,
    "grind": build_grind,
    "hole_search": build_hole_search,
    "slot": build_slot,
}
