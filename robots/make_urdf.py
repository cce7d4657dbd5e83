"""Generate robots/puma260_gripper.urdf: a PUMA-260-like 6R arm (standard DH) with a wrist
force/torque sensor joint and a two-finger parallel-jaw gripper. Run: python robots/make_urdf.py
"""

from __future__ import annotations

import math
from pathlib import Path

# Standard DH of a PUMA 260 (Unimation 200 series; Corke's PUMA 560 layout scaled):
# (d, a, alpha) per joint; theta is the joint variable. Lengths in m.
DH = [
    (0.0, 0.0, math.pi / 2),
    (0.0, 0.2032, 0.0),
    (0.1259, 0.0, -math.pi / 2),
    (0.2032, 0.0, math.pi / 2),
    (0.0, 0.0, -math.pi / 2),
    (0.0556, 0.0, 0.0),
]
# Joint ranges (deg): the 200 series' spans (308, 314, 292, 578, 244) centred; the wrist roll
# (real span 534 deg) is limited to +-150 deg so that a long thread needs regrasps.
LIMITS_DEG = [(-154, 154), (-157, 157), (-146, 146), (-289, 289), (-122, 122), (-150, 150)]
EFFORT = [18.0, 25.0, 15.0, 3.0, 3.0, 2.0]  # N*m, motor limits of a small arm
VELOCITY = [3.0, 3.0, 3.0, 5.0, 5.0, 6.0]  # rad/s
MASS = [2.0, 2.5, 1.2, 0.6, 0.3, 0.1]  # kg
# Reflected motor inertia (rotor inertia x gear ratio^2) about each joint axis, kg*m^2: lumped
# into the link's izz (the joint axis is the link frame's z). It dominates a geared wrist.
ROTOR = [0.05, 0.05, 0.03, 0.02, 0.02, 0.01]
GREY, ORANGE, DARK = "0.7 0.7 0.72 1", "0.95 0.55 0.1 1", "0.25 0.25 0.28 1"
COLOR_NAMES = {GREY: "grey", ORANGE: "orange", DARK: "dark"}

SENSOR_MASS, SENSOR_R, SENSOR_H = 0.12, 0.03, 0.02
PALM = (0.03, 0.05, 0.012)  # half extents: N, O, A
PALM_MASS = 0.25
FINGER = (0.008, 0.006, 0.025)  # half extents
FINGER_MASS = 0.03
FINGER_TRAVEL = 0.03  # m per finger, from closed (touching) to open
TCP_DEPTH = 0.047  # m below the palm: the tool centre point, 3 mm above the fingertips


def box_inertia(m: float, hx: float, hy: float, hz: float) -> tuple[float, float, float]:
    """Principal inertias of a solid box from its half extents."""
    return (
        m * ((2 * hy) ** 2 + (2 * hz) ** 2) / 12,
        m * ((2 * hx) ** 2 + (2 * hz) ** 2) / 12,
        m * ((2 * hx) ** 2 + (2 * hy) ** 2) / 12,
    )


def f(v: tuple[float, ...]) -> str:
    return " ".join(f"{x:.6g}" for x in v)


def inertial(m: float, com: tuple[float, float, float], half: tuple[float, float, float],
             rotor: float = 0.0) -> str:
    ixx, iyy, izz = box_inertia(m, *half)
    # A valid tensor needs izz <= ixx + iyy: the rotor adds half its inertia transversally,
    # as a disc does.
    ixx, iyy, izz = ixx + rotor / 2, iyy + rotor / 2, izz + rotor
    return (
        f'    <inertial><origin xyz="{f(com)}"/><mass value="{m}"/>'
        f'<inertia ixx="{ixx:.6g}" iyy="{iyy:.6g}" izz="{izz:.6g}" ixy="0" ixz="0" iyz="0"/>'
        "</inertial>\n"
    )


def box(center: tuple[float, float, float], half: tuple[float, float, float], rgba: str,
        collision: bool = True) -> str:
    geo = f'<geometry><box size="{f(tuple(2 * h for h in half))}"/></geometry>'
    out = (f'    <visual><origin xyz="{f(center)}"/>{geo}'
           f'<material name="{COLOR_NAMES[rgba]}"><color rgba="{rgba}"/></material></visual>\n')
    if collision:
        out += f'    <collision><origin xyz="{f(center)}"/>{geo}</collision>\n'
    return out


def cylinder(center: tuple[float, float, float], r: float, length: float, rgba: str) -> str:
    geo = f'<geometry><cylinder radius="{r}" length="{length}"/></geometry>'
    return (f'    <visual><origin xyz="{f(center)}"/>{geo}'
            f'<material name="{COLOR_NAMES[rgba]}"><color rgba="{rgba}"/></material></visual>\n'
            f'    <collision><origin xyz="{f(center)}"/>{geo}</collision>\n')


def arm_link(i: int) -> str:
    """Link i+1 in its own (post-theta) DH frame; its geometry runs along (a, 0, d)."""
    d, a, _ = DH[i]
    w = 0.035 if i < 3 else 0.025
    body = ""
    if abs(d) > 1e-9:
        body += box((0, 0, d / 2), (w, w, abs(d) / 2 + w * 0.5), GREY if i % 2 else ORANGE)
    if abs(a) > 1e-9:
        body += box((a / 2, 0, d), (abs(a) / 2 + w * 0.5, w, w), ORANGE)
    if not body:
        body += cylinder((0, 0, 0), w, 2 * w, GREY)
    com = (a / 2, 0.0, d / 2 if abs(a) < 1e-9 else d)
    half = (max(abs(a) / 2, w), w, max(abs(d) / 2, w))
    return (f'  <link name="link{i + 1}">\n' + inertial(MASS[i], com, half, ROTOR[i]) + body
            + "  </link>\n")


def urdf() -> str:
    out = ['<?xml version="1.0"?>\n<robot name="puma260_gripper">\n']
    out.append('  <link name="base">\n' + inertial(5.0, (0, 0, -0.05), (0.06, 0.06, 0.05))
               + box((0, 0, -0.06), (0.06, 0.06, 0.06), DARK) + "  </link>\n")
    parent, origin_xyz, origin_rpy = "base", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    for i in range(6):
        lo, hi = (math.radians(x) for x in LIMITS_DEG[i])
        out.append(arm_link(i))
        out.append(
            f'  <joint name="joint{i + 1}" type="revolute"><parent link="{parent}"/>'
            f'<child link="link{i + 1}"/><origin xyz="{f(origin_xyz)}" rpy="{f(origin_rpy)}"/>'
            f'<axis xyz="0 0 1"/><limit lower="{lo:.6f}" upper="{hi:.6f}" '
            f'effort="{EFFORT[i]}" velocity="{VELOCITY[i]}"/><dynamics damping="0.0"/></joint>\n'
        )
        d, a, alpha = DH[i]
        parent, origin_xyz, origin_rpy = f"link{i + 1}", (a, 0.0, d), (alpha, 0.0, 0.0)
    # The flange is link6's frame moved by d6; the sensor joint sits there.
    sensor_half = (SENSOR_R, SENSOR_R, SENSOR_H / 2)
    out.append('  <link name="sensor">\n' + inertial(SENSOR_MASS, (0, 0, SENSOR_H / 2), sensor_half)
               + cylinder((0, 0, SENSOR_H / 2), SENSOR_R, SENSOR_H, DARK) + "  </link>\n")
    out.append(f'  <joint name="flange" type="fixed"><parent link="link6"/><child link="sensor"/>'
               f'<origin xyz="{f(origin_xyz)}" rpy="0 0 0"/></joint>\n')
    out.append('  <link name="palm">\n' + inertial(PALM_MASS, (0, 0, PALM[2]), PALM)
               + box((0, 0, PALM[2]), PALM, GREY) + "  </link>\n")
    out.append(f'  <joint name="ft_sensor" type="fixed"><parent link="sensor"/><child link="palm"/>'
               f'<origin xyz="0 0 {SENSOR_H}"/></joint>\n')
    # Fingers slide along tool O (y); q = 0 is closed (inner faces touching the tool axis).
    for side, sign in (("left", 1.0), ("right", -1.0)):
        center = (0.0, sign * FINGER[1], FINGER[2])
        out.append(f'  <link name="finger_{side}">\n' + inertial(FINGER_MASS, center, FINGER)
                   + box(center, FINGER, DARK) + "  </link>\n")
        out.append(
            f'  <joint name="finger_{side}_joint" type="prismatic"><parent link="palm"/>'
            f'<child link="finger_{side}"/><origin xyz="0 0 {2 * PALM[2]}"/>'
            f'<axis xyz="0 {sign} 0"/><limit lower="0" upper="{FINGER_TRAVEL}" effort="40" '
            f'velocity="0.1"/></joint>\n'
        )
    # Tool centre point: between the fingertips, axes = N, O, A (massless marker link).
    out.append('  <link name="tool"><inertial><mass value="0.001"/>'
               '<inertia ixx="1e-8" iyy="1e-8" izz="1e-8" ixy="0" ixz="0" iyz="0"/></inertial>'
               "</link>\n")
    out.append(f'  <joint name="tcp" type="fixed"><parent link="palm"/><child link="tool"/>'
               f'<origin xyz="0 0 {2 * PALM[2] + TCP_DEPTH}"/></joint>\n')
    out.append("</robot>\n")
    return "".join(out)


if __name__ == "__main__":
    path = Path(__file__).with_name("puma260_gripper.urdf")
    path.write_text(urdf())
    print(f"wrote {path}")
