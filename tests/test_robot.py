"""The robot description (docs/robot.md): its numbers, URDF, kinematics and mirroring."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from phasmid.shared.world import robot as R


def test_urdf_has_26_actuated_joints_within_the_spec_limits():
    root = ET.fromstring(R.urdf())
    joints = [j for j in root.iter("joint") if j.get("type") == "revolute"]
    assert len(joints) == 26
    for j in joints:
        name = j.get("name")
        lo, hi = float(j.find("limit").get("lower")), float(j.find("limit").get("upper"))
        kind = name.split("_", 1)[1]
        if kind in R.LIMITS:
            assert (lo, hi) == R.LIMITS[kind]


def test_total_mass_matches_spec():
    root = ET.fromstring(R.urdf())
    total = sum(float(link.find("inertial/mass").get("value")) for link in root.iter("link"))
    assert total == pytest.approx(42.5, abs=0.2) == R.total_mass()


def test_standing_pose_puts_the_feet_about_041_m_below_the_base():
    for leg in R.LEGS:
        foot = R.foot_in_body_frame(leg, R.STANDING_POSE)
        assert foot[2] == pytest.approx(-0.41, abs=0.015)
    assert R.standing_height() == pytest.approx(0.41, abs=0.015)


def test_same_protraction_moves_left_and_right_feet_forward_by_mirrored_joint_angles():
    for left, right in ((0, 1), (2, 3), (4, 5)):
        lf0 = R.foot_in_body_frame(R.LEGS[left], R.STANDING_POSE)
        rf0 = R.foot_in_body_frame(R.LEGS[right], R.STANDING_POSE)
        dl, al = R.protraction_to_joints(R.LEGS[left], 0.2)
        dr, ar = R.protraction_to_joints(R.LEGS[right], 0.2)
        assert (dl, al) == pytest.approx((-dr, -ar))
        lf = R.foot_in_body_frame(R.LEGS[left], (dl, al, 1.5, -2.0))
        rf = R.foot_in_body_frame(R.LEGS[right], (dr, ar, 1.5, -2.0))
        assert lf[0] > lf0[0] + 0.03 and rf[0] > rf0[0] + 0.03  # both feet forward
        assert lf[0] - lf0[0] == pytest.approx(rf[0] - rf0[0], abs=1e-9)


def test_opposite_delta_and_alpha_yaw_the_leg_and_equal_ones_roll_it():
    leg = R.LEGS[2]
    base = R.foot_in_leg_frame(R.STANDING_POSE)
    yawed = R.foot_in_leg_frame((0.1, -0.1, 1.5, -2.0))
    rolled = R.foot_in_leg_frame((0.1, 0.1, 1.5, -2.0))
    assert abs(yawed[2] - base[2]) < 0.01 and abs(yawed[1] - base[1]) > 0.04  # sideways in the leg frame = fore-aft
    assert abs(rolled[2] - base[2]) > 0.01 or abs(rolled[1] - base[1]) > 0.01
    assert leg.protraction_sign == -1 and R.LEGS[3].protraction_sign == 1


def test_beta_up_and_gamma_folded_lift_the_foot():
    low = R.foot_in_leg_frame(R.STANDING_POSE)
    high = R.foot_in_leg_frame((0.0, 0.0, 2.1, -2.6))
    assert high[2] - low[2] > 0.08


def test_clamp_keeps_commands_inside_the_limits():
    q = R.clamp_to_limits([2.0, -2.0, 3.0, -3.0])
    assert q == [R.LIMITS["delta"][1], R.LIMITS["alpha"][0], R.LIMITS["beta"][1], R.LIMITS["gamma"][0]]


def test_forward_kinematics_agrees_with_sapien_link_poses():
    sapien = pytest.importorskip("sapien")
    import os
    import tempfile

    scene = sapien.Scene([sapien.physx.PhysxCpuSystem()])
    fd, path = tempfile.mkstemp(suffix=".urdf")
    with os.fdopen(fd, "w") as f:
        f.write(R.urdf())
    builder = scene.create_urdf_loader().load_file_as_articulation_builder(path)
    os.unlink(path)
    for lb in builder.link_builders:
        lb.visual_records = []
    robot = builder.build(fix_root_link=True)
    names = [j.name for j in robot.active_joints]
    rng = np.random.default_rng(3)
    q = np.zeros(len(names))
    angles = {}
    for leg in R.LEGS:
        a = [rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(0.8, 2.0), rng.uniform(-2.5, -1.5)]
        angles[leg.index] = a
        for n, v in zip(leg.joint_names(), a, strict=True):
            q[names.index(n)] = v
    # SAPIEN's own kinematics of the URDF (pinocchio): link poses for these joint angles
    pm = robot.create_pinocchio_model()
    pm.compute_forward_kinematics(q)
    link_names = [link.name for link in robot.links]
    for leg in R.LEGS:
        shank = pm.get_link_pose(link_names.index(f"{leg.prefix}_shank"))
        foot_world = shank.to_transformation_matrix() @ np.array([R.FOOT_CENTRE, 0, 0, 1])
        expect = R.foot_in_body_frame(leg, angles[leg.index])
        assert foot_world[:3] == pytest.approx(expect, abs=1e-4)
    assert math.isfinite(R.standing_height())


def test_compiled_leg_kinematics_equal_the_robot_description():
    from phasmid.services.legs.local.kinematics import feet_in_body_frame

    q = np.random.default_rng(5).uniform(-0.4, 0.4, (6, 4)) + np.array(R.STANDING_POSE)
    expect = np.stack([R.foot_in_body_frame(leg, q[leg.index]) for leg in R.LEGS])
    assert feet_in_body_frame(q) == pytest.approx(expect, abs=1e-12)
    assert R.feet_in_body_frame(q) == pytest.approx(expect, abs=1e-12)


def test_the_straight_stroke_moves_every_foot_fore_aft_by_the_same_length():
    length = R.stroke_length(0.2)
    q0 = np.asarray(R.STANDING_POSE)
    for leg in R.LEGS:
        per_unit = R.fore_aft_joints(leg, 0.2)
        feet = np.array([R.foot_in_body_frame(leg, q0 + p * per_unit) for p in np.linspace(-1, 1, 9)])
        assert feet[-1, 0] - feet[0, 0] == pytest.approx(2 * length, abs=0.004)
        assert np.ptp(feet[:, 1]) < 0.008 and np.ptp(feet[:, 2]) < 0.004, leg.name  # on a line, level
    arc = R.fore_aft_joints(R.LEGS[0], 0.2, straight=0.0)
    sideways = R.foot_in_body_frame(R.LEGS[0], q0 + arc)[1] - R.foot_in_body_frame(R.LEGS[0], q0 - arc)[1]
    assert abs(sideways) > 0.05  # a pure yaw swings the front foot out on an arc


def test_the_sensed_stroke_follows_the_primitives_in_swing_and_stance():
    from phasmid.services.legs.local.kinematics import feet_in_body_frame, sensed_strokes, stroke_scales
    from phasmid.services.legs.local.leg import stroke_of
    from phasmid.services.legs.motor.network import ideal_command
    from phasmid.shared.settings.config import GaitConfig

    gait = GaitConfig()
    scales = stroke_scales(gait.protraction, gait.straight_stroke)
    for kind in ("swing", "stance"):
        for u in (0.0, 0.3, 0.5, 0.8, 1.0):
            q = np.array([ideal_command(i, kind, u, 1.0, gait) for i in range(R.LEG_COUNT)])
            # the lift of a swing draws the foot in: the stroke is read from its yaw, which lifting leaves
            assert sensed_strokes(feet_in_body_frame(q), scales) == pytest.approx([stroke_of(kind, u)] * 6, abs=0.01)
