"""The thread model's pure geometry: exact values, no PyBullet."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from skilllang.cell.parts import BlockGeometry, BoltGeometry
from skilllang.cell.thread import (
    Kinematics,
    ThreadGeometry,
    ThreadParams,
    bristle_friction,
    clockwise_angle,
    contact_wrench,
    damping_coefficient,
    helical_error,
    helix_height,
    hole_coordinates,
    hole_profile_contact,
    initial_state,
    is_jammed,
    next_state,
    quat_multiply,
    quat_rotate,
    ramp_turn,
    reduced_mass,
    sawtooth_support,
    seat_angle,
    self_locking,
    side_wall_contact,
    stable_stiffness,
    tilt_angle,
    twist_angle,
    unwrap_angle,
    wrap_angle,
)

P = 0.003


def quat_about(axis: tuple[float, float, float], angle: float) -> tuple[float, float, float, float]:
    s = math.sin(angle / 2)
    return (axis[0] * s, axis[1] * s, axis[2] * s, math.cos(angle / 2))


def test_quat_rotate_quarter_turn_about_z():
    x, y, z = quat_rotate(quat_about((0, 0, 1), math.pi / 2), (1.0, 0.0, 0.0))
    assert (x, y, z) == pytest.approx((0.0, 1.0, 0.0), abs=1e-15)


def test_hole_coordinates_of_a_point_in_a_rotated_offset_frame():
    # hole frame at (1, 2, 3), turned a quarter turn about z: world +y is the frame's +x
    q = quat_about((0, 0, 1), math.pi / 2)
    assert hole_coordinates((1.0, 2.5, 2.0), (1.0, 2.0, 3.0), q) == pytest.approx(
        (0.5, 0.0, -1.0), abs=1e-15
    )


def test_wrap_angle_range_and_values():
    assert wrap_angle(math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(0.25) == 0.25


def test_unwrap_counts_whole_turns():
    theta = 0.0
    for k in range(1, 41):  # 40 steps of a tenth of a turn clockwise: four turns
        theta = unwrap_angle(theta, wrap_angle(k * math.tau / 10))
    assert theta == pytest.approx(4 * math.tau)
    for k in range(1, 21):  # back two turns
        theta = unwrap_angle(theta, wrap_angle(4 * math.tau - k * math.tau / 10))
    assert theta == pytest.approx(2 * math.tau)


def test_twist_and_clockwise_angle():
    q = quat_about((0, 0, 1), 0.7)
    assert twist_angle(q) == pytest.approx(0.7)
    # clockwise seen from the head is a rotation about the hole's -z
    assert clockwise_angle(quat_about((0, 0, -1), 0.7)) == pytest.approx(0.7)


def test_twist_ignores_a_swing():
    swing = quat_about((1, 0, 0), 0.2)
    twist = quat_about((0, 0, 1), 0.5)
    assert twist_angle(quat_multiply(swing, twist)) == pytest.approx(0.5, abs=1e-12)


def test_tilt_angle():
    assert tilt_angle(quat_about((0, 1, 0), 0.1)) == pytest.approx(0.1)
    assert tilt_angle(quat_about((0, 0, 1), 2.0)) == pytest.approx(0.0, abs=1e-15)


def test_sawtooth_support_values():
    top = -0.0015
    assert sawtooth_support(0.0, 0.0, P, top) == top
    assert sawtooth_support(math.pi, 0.0, P, top) == pytest.approx(top - P / 2)
    assert sawtooth_support(-math.pi / 2, 0.0, P, top) == pytest.approx(top - 0.75 * P)
    # counterclockwise through the start: the support drops by one pitch
    assert sawtooth_support(1e-9, 0.0, P, top) - sawtooth_support(-1e-9, 0.0, P, top) == (
        pytest.approx(P, rel=1e-6)
    )
    assert ramp_turn(-1e-9, 0.0) == -1 and ramp_turn(1e-9, 0.0) == 0
    assert ramp_turn(2.5 * math.tau, math.tau) == 1


def test_helix_and_error():
    top = -0.001
    assert helix_height(2 * math.tau, 0.0, P, top) == pytest.approx(top - 2 * P)
    assert helical_error(top - 2 * P + 0.0004, 2 * math.tau, 0.0, P, top) == pytest.approx(0.0004)
    # the helix continues the start ramp where the ramp wraps
    assert helix_height(math.tau, 0.0, P, top) == pytest.approx(
        sawtooth_support(math.tau - 1e-12, 0.0, P, top)
    )
    assert seat_angle(0.0, P, top, 0.019) == pytest.approx(6 * math.tau)


def test_hole_profile_face_chamfer_bore():
    c, w = 0.0003, 0.0015
    # over the hole's core: no contact; above the face: none
    assert hole_profile_contact(0.0002, -0.005, c, w) == (0.0, 0.0, 0.0)
    assert hole_profile_contact(0.004, 0.0001, c, w) == (0.0, 0.0, 0.0)
    d, nr, nz = hole_profile_contact(0.004, -0.0005, c, w)  # into the face
    assert (d, nr, nz) == pytest.approx((0.0005, 0.0, 1.0))
    d, nr, nz = hole_profile_contact(c + 0.0002, -0.004, c, w)  # into the bore wall
    assert (d, nr, nz) == pytest.approx((0.0002, -1.0, 0.0))
    d, nr, nz = hole_profile_contact(c + w / 2, -w / 2 - 0.0001, c, w)  # into the 45-degree chamfer
    s = math.sqrt(0.5)
    assert (d, nr, nz) == pytest.approx((0.0001 * s, -s, s))


def test_jam_test():
    assert not is_jammed(0.01, 5.0, 0.08, 20.0)
    assert is_jammed(0.09, 5.0, 0.08, 20.0)
    assert is_jammed(0.01, 21.0, 0.08, 20.0)


def test_stability_helpers():
    dt = 1 / 240
    assert stable_stiffness(3000.0, 0.5, dt, 0.5) == 3000.0
    assert stable_stiffness(3000.0, 0.02, dt, 0.5) == pytest.approx(0.02 * 120.0**2)
    k = stable_stiffness(1e6, 0.02, dt, 0.5)
    assert math.sqrt(k / 0.02) * dt == pytest.approx(0.5)
    assert damping_coefficient(100.0, 1.0, 0.5, dt) == pytest.approx(10.0)
    assert damping_coefficient(1e6, 0.02, 1.0, dt) == pytest.approx(0.02 / dt)
    assert reduced_mass(1.0, 1.0) == 0.5
    assert reduced_mass(math.inf, 0.3) == 0.3


def test_bristle_friction_sticks_then_slips():
    k, limit = 10.0, 0.01
    # a small turn from the anchor: a spring back towards it
    tau, anchor = bristle_friction(0.0005, 0.0, 0.0, k, 0.0, limit)
    assert (tau, anchor) == (pytest.approx(-0.005), 0.0)
    # beyond limit / k it slips: full limit, anchor dragged to limit / k behind
    tau, anchor = bristle_friction(0.01, 0.0, 0.0, k, 0.0, limit)
    assert (tau, anchor) == (pytest.approx(-0.01), pytest.approx(0.009))
    tau, anchor = bristle_friction(-0.01, 0.0, 0.0, k, 0.0, limit)
    assert (tau, anchor) == (pytest.approx(0.01), pytest.approx(-0.009))
    # damping adds to the spring but never beyond the limit
    tau, _ = bristle_friction(0.0005, 0.0, 1.0, k, 0.003, limit)
    assert tau == pytest.approx(-0.008)
    tau, _ = bristle_friction(0.0005, 0.0, 1.0, k, 0.03, limit)
    assert tau == pytest.approx(-0.01)


def test_self_locking_condition():
    assert self_locking(0.3, 0.003, 0.005)  # wood, coarse wooden thread
    assert not self_locking(0.05, 0.003, 0.005)


def _g() -> ThreadGeometry:
    return ThreadGeometry.of(BoltGeometry(), BlockGeometry(), ThreadParams())


def test_state_machine_entry_engage_seat_and_back():
    g, p = _g(), ThreadParams()
    kw = dict(rho=0.0, tilt=0.0, radial_force=0.0)
    assert next_state(g, p, "free", 0.0, pz=0.001, theta_prev=0, theta=0, **kw)[0] == "free"
    assert next_state(g, p, "free", 0.0, pz=-0.001, theta_prev=0, theta=0, **kw)[0] == "on_start"
    # on the chamfer or against the bore wall the tip is in the hole's mouth too
    wall = dict(kw, rho=g.clearance * 1.5)
    assert next_state(g, p, "free", 0.0, pz=-0.005, theta_prev=0, theta=0, **wall)[0] == (
        "on_start"
    )
    # beyond the chamfer it is on (or in) the face: stays free
    off = dict(kw, rho=g.clearance + g.chamfer + 1e-4)
    assert next_state(g, p, "free", 0.0, pz=-0.001, theta_prev=0, theta=0, **off)[0] == "free"
    # clockwise past the start with the tip on the flank engages; theta_e one turn back
    z = g.top - 0.99 * g.pitch
    st1, te = next_state(g, p, "on_start", 0.0, pz=z, theta_prev=math.tau - 0.01,
                         theta=math.tau + 0.01, **kw)
    assert (st1, te) == ("engaged", pytest.approx(0.0))
    # counterclockwise through the start does not engage
    st2, _ = next_state(g, p, "on_start", 0.0, pz=z, theta_prev=0.01, theta=-0.01, **kw)
    assert st2 == "on_start"
    seat = seat_angle(0.0, g.pitch, g.top, g.thread_length)
    deep = dict(kw, pz=-g.thread_length)
    assert next_state(g, p, "engaged", 0.0, theta_prev=seat - 0.01, theta=seat + 0.01,
                      **deep)[0] == "seated"
    assert next_state(g, p, "seated", 0.0, theta_prev=seat, theta=seat - 0.01,
                      **deep)[0] == "engaged"
    # unscrewed back to the start flank
    assert next_state(g, p, "engaged", 0.0, pz=g.top - g.pitch, theta_prev=math.tau,
                      theta=math.tau - 0.01, **kw)[0] == "on_start"
    # pulled straight out above the thread's top: out of the thread, whatever the angle
    for state in ("engaged", "jammed", "seated"):
        assert next_state(g, p, state, 0.0, pz=g.top + 1e-4, theta_prev=3 * math.tau,
                          theta=3 * math.tau, **kw)[0] == "on_start"
    with pytest.raises(ValueError, match="unknown thread state"):
        next_state(g, p, "stuck", 0.0, pz=0.0, theta_prev=0.0, theta=0.0, **kw)


def test_state_machine_jams_and_recovers():
    g, p = _g(), ThreadParams()
    kw = dict(rho=0.0, pz=-0.006, theta_prev=3 * math.tau, theta=3 * math.tau + 0.01)
    assert next_state(g, p, "engaged", 0.0, tilt=0.1, radial_force=0.0, **kw)[0] == "jammed"
    assert next_state(g, p, "engaged", 0.0, tilt=0.0, radial_force=30.0, **kw)[0] == "jammed"
    # hysteresis: leaves the jam only well inside the limits
    assert next_state(g, p, "jammed", 0.0, tilt=0.8 * p.tilt_jam, radial_force=0.0,
                      **kw)[0] == "jammed"
    assert next_state(g, p, "jammed", 0.0, tilt=0.1 * p.tilt_jam, radial_force=1.0,
                      **kw)[0] == "engaged"
    # engaging with a tilted bolt cross-threads at once
    z = g.top - 0.9 * g.pitch
    assert next_state(g, p, "on_start", 0.0, rho=0.0, pz=z, theta_prev=-0.01, theta=0.01,
                      tilt=0.1, radial_force=0.0)[0] == "jammed"


@given(st.floats(-50.0, 50.0), st.floats(-3.0, 3.0))
def test_sawtooth_stays_within_one_pitch_below_top(theta, start):
    top = -0.0015
    s = sawtooth_support(theta, start, P, top)
    assert top - P <= s <= top


def test_params_reject_bad_values():
    with pytest.raises(ValueError, match="k_axial"):
        ThreadParams(k_axial=-1.0)
    with pytest.raises(ValueError, match="max_omega_dt"):
        ThreadParams(max_omega_dt=1.5)


def test_initial_state_from_the_placed_pose():
    g = _g()
    assert initial_state(g, 0.0, 0.002, 0.3) == ("free", 0.0)
    assert initial_state(g, 0.005, -0.006, 0.3) == ("free", 0.0)  # beside the hole, in the block
    assert initial_state(g, 0.001, -0.001, 0.3)[0] == "on_start"  # on the chamfer
    assert initial_state(g, 0.0, g.top - 0.5 * g.pitch, 0.3)[0] == "on_start"
    pz = g.top - 2.5 * g.pitch
    state, theta_e = initial_state(g, 0.0, pz, 0.3)
    assert state == "engaged"
    assert helix_height(0.3, theta_e, g.pitch, g.top) == pytest.approx(pz)  # on its helix
    assert initial_state(g, 0.0, -g.thread_length, 0.3)[0] == "seated"


def _kin(g: ThreadGeometry, tip, theta=0.0, theta_e=0.0, axis=(0.0, 0.0, 1.0)) -> Kinematics:
    """At rest, heavy enough that no stiffness is capped, friction anchored where it is."""
    com = (tip[0] + 0.015 * axis[0], tip[1] + 0.015 * axis[1], tip[2] + 0.015 * axis[2])
    zero = (0.0, 0.0, 0.0)
    return Kinematics(tip=tip, axis=axis, com=com, theta=theta, theta_e=theta_e, theta_dot=0.0,
                      v_rel=zero, w_rel=zero, m_axial=10.0, m_perp=10.0, i_eff=1.0, dt=1 / 240,
                      anchor=theta, face_depth_limit=0.03)


def test_contact_wrench_engaged_offset_gives_minus_k_radial_offset():
    g, p = _g(), ThreadParams()
    theta = 3 * math.tau
    z = helix_height(theta, 0.0, g.pitch, g.top)
    w = contact_wrench(g, p, "engaged", _kin(g, (0.001, 0.0, z), theta=theta))
    assert w.radial_force == pytest.approx((-p.k_radial * 0.001, 0.0))
    assert w.force == pytest.approx((-p.k_radial * 0.001, 0.0, 0.0))
    assert w.axial_force == pytest.approx(0.0, abs=1e-12)
    assert w.radial_load == pytest.approx(p.k_radial * 0.001)


def test_contact_wrench_helical_error_gives_axial_force_and_lead_torque():
    g, p = _g(), ThreadParams()
    theta = 3 * math.tau
    z = helix_height(theta, 0.0, g.pitch, g.top) + 0.001  # 1 mm too far out
    w = contact_wrench(g, p, "engaged", _kin(g, (0.0, 0.0, z), theta=theta))
    pull = p.k_axial * 0.001
    assert w.axial_force == pytest.approx(-pull)  # pulled in
    assert w.helix_error == pytest.approx(0.001)
    # the pull turns the bolt clockwise (down the helix), friction at its anchor adds nothing
    assert w.axis_torque == pytest.approx(-pull * g.pitch / math.tau)
    assert w.torque[2] == pytest.approx(pull * g.pitch / math.tau)  # clockwise is about -z


def test_contact_wrench_seated_torsional_stop():
    g, p = _g(), ThreadParams()
    seat = seat_angle(0.0, g.pitch, g.top, g.thread_length)
    w = contact_wrench(g, p, "seated", _kin(g, (0.0, 0.0, -g.thread_length), theta=seat + 0.1))
    assert w.axis_torque == pytest.approx(-p.k_seat_torsion * 0.1)
    assert w.helix_error == pytest.approx(0.0, abs=1e-12)


def test_contact_wrench_face_and_start_flank():
    g, p = _g(), ThreadParams()
    w = contact_wrench(g, p, "free", _kin(g, (0.01, 0.0, -0.0005)))
    assert w.force == pytest.approx((0.0, 0.0, p.k_face * 0.0005))
    # on the start flank, half a turn past the start: the flank is half a pitch below the top
    z = g.top - 0.5 * g.pitch - 0.001
    w = contact_wrench(g, p, "on_start", _kin(g, (0.0, 0.0, z), theta=math.pi))
    assert w.axial_force == pytest.approx(p.k_axial * 0.001)
    # free above the face: nothing at all
    w = contact_wrench(g, p, "free", _kin(g, (0.01, 0.0, 0.001)))
    assert w.force == (0.0, 0.0, 0.0) and w.axis_torque == 0.0


def test_side_wall_contact_is_the_nearest_side():
    face = (-0.03, 0.03, -0.02, 0.02)
    assert side_wall_contact(0.0295, 0.0, face) == pytest.approx((0.0005, 1.0, 0.0))
    assert side_wall_contact(-0.029, 0.001, face) == pytest.approx((0.001, -1.0, 0.0))
    assert side_wall_contact(0.01, -0.0198, face) == pytest.approx((0.0002, 0.0, -1.0))
    assert side_wall_contact(0.0, 0.019, face) == pytest.approx((0.001, 0.0, 1.0))


def test_a_tip_under_the_face_near_a_side_is_pushed_out_through_the_side():
    """A tip that went down beside the block and comes back under its face meets the side: the
    push is across the side, not up along the axis (which pushed such a tip 10 mm up at
    100 N and more). Just under the face, as in every contact on it, the face pushes it up."""
    g, p = _g(), ThreadParams()
    x1 = g.face[1]
    w = contact_wrench(g, p, "free", _kin(g, (x1 - 0.0005, 0.0, -0.01)))
    assert w.force == pytest.approx((p.k_face * 0.0005, 0.0, 0.0))
    assert w.axial_force == 0.0
    w = contact_wrench(g, p, "free", _kin(g, (x1 - 0.005, 0.0, -0.0005)))  # 5 mm in from the side
    assert w.force == pytest.approx((0.0, 0.0, p.k_face * 0.0005))
    y0 = g.face[2]
    w = contact_wrench(g, p, "free", _kin(g, (0.0, y0 + 0.002, -0.004)))
    assert w.force == pytest.approx((0.0, -p.k_face * 0.002, 0.0))
    w = contact_wrench(g, p, "free", _kin(g, (x1 + 0.0005, 0.0, -0.01)))  # beside it: nothing
    assert w.force == (0.0, 0.0, 0.0)


@given(st.floats(-0.003, 0.003), st.floats(-0.003, 0.003), st.floats(-0.02, 0.002),
       st.floats(-20.0, 20.0))
def test_free_and_start_contacts_only_push(x, y, z, theta):
    g, p = _g(), ThreadParams()
    for state in ("free", "on_start"):
        w = contact_wrench(g, p, state, _kin(g, (x, y, z), theta=theta))
        # unilateral: out of the face, out of the bore wall, up from the start flank
        assert w.axial_force >= -1e-9
        assert w.radial_force[0] * x + w.radial_force[1] * y <= 1e-12


@given(st.floats(-0.002, 0.002), st.floats(-0.002, 0.002), st.floats(1.0, 4.0))
def test_engaged_cross_force_points_back_to_the_axis(x, y, turns):
    g, p = _g(), ThreadParams()
    theta = turns * math.tau
    z = helix_height(theta, 0.0, g.pitch, g.top)
    w = contact_wrench(g, p, "engaged", _kin(g, (x, y, z), theta=theta))
    assert w.radial_force == pytest.approx((-p.k_radial * x, -p.k_radial * y), abs=1e-9)


@given(st.floats(-30.0, 30.0), st.floats(-30.0, 30.0))
def test_turning_counterclockwise_never_engages(theta_prev, step):
    g, p = _g(), ThreadParams()
    theta = theta_prev - abs(step) * 0.01
    state, _ = next_state(g, p, "on_start", 0.0, rho=0.0, pz=g.top - 0.9 * g.pitch,
                          theta_prev=theta_prev, theta=theta, tilt=0.0, radial_force=0.0)
    assert state == "on_start"
