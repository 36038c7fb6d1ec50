"""End-effector tasks in closed loop: every controller on every task, the posture, a singular
configuration passed on the UR5, and bad tasks refused before any run."""

import math
import warnings
from dataclasses import replace

import numpy as np
import pytest

from cobot_uk.analysis.metrics import tracking_metrics
from cobot_uk.constraints import OrientationConstraint, PlaneConstraint, PositionConstraint, Stack
from cobot_uk.controllers import CONTROLLERS
from cobot_uk.dynamics import KinematicModel
from cobot_uk.errors import InvalidParameterError, SingularityWarning, UnknownNameError
from cobot_uk.paths import OrientationPoint, OrientationTarget
from cobot_uk.robots import load_robot
from cobot_uk.scenario import build_simulation, scenario_from_mapping
from cobot_uk.scenario.defaults import default_scenario
from cobot_uk.trajectories.base import Trajectory

TASKS = ("circle", "line", "eight", "plane", "pose")


def _short(robot, task, duration, **changes):
    sc = default_scenario(robot, task)
    return replace(sc, task=replace(sc.task, duration_s=duration, **changes))


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_every_controller_runs_an_end_effector_task(name):
    """Task-space controllers on the rows, the others on the inverse kinematics' joint
    reference; every one measured on the same rows, on the true state."""
    sc = _short("panda", "circle", 0.5)
    sim = build_simulation(sc, name)
    r = sim.run(0.5)
    m = tracking_metrics(r)
    assert r.completed and r.task is not None and r.task.units == ("m", "m", "m")
    if name != "uk-p1":  # p1 alone has no position feedback (it drifts by construction)
        assert m.max_error < 20.0  # mm, within half a second from rest on the path
    assert np.allclose(r.task.reference[0], r.task.position[0], atol=1e-6)  # starts on it
    assert (sim.task.frames != ()) == CONTROLLERS[name].task_space


@pytest.mark.slow
@pytest.mark.parametrize("task", TASKS)
def test_the_uk_controller_follows_each_task_on_the_panda(task):
    r = build_simulation(_short("panda", task, 4.0), "uk-arc").run(4.0)
    m = tracking_metrics(r)
    assert r.completed
    assert m.rms_error < 4.0 and m.steady_error < 6.0, m  # mm, unknown 1 kg payload
    if task == "pose":
        assert m.extra["orientation_max_deg"] < 1.5
        assert r.task.units == ("m",) * 3 + ("rad",) * 3
    if task == "plane":  # the plane row itself (where the payload's weight pulls)
        assert np.abs(r.task.error[:, 0]).max() < 6e-3
    assert 0.05 < m.extra["sigma_min"] < 10.0  # far from a singularity, and logged


@pytest.mark.slow
def test_p2_removes_an_initial_offset_from_the_path():
    sc = _short("panda", "circle", 3.0, initial_offset_deg=4.0)
    r = build_simulation(sc, "uk-arc").run(3.0)
    err = np.linalg.norm(r.task.error, axis=1) * 1e3
    assert err[0] > 20.0 and err[-500:].max() < 5.0


@pytest.mark.slow
def test_self_motion_drifts_without_a_posture_and_stays_bounded_with_one():
    """3 rows on 7 joints: the UK force (least Mbar^-1 norm) leaves 4 freedoms alone. Over
    14 s of circles (3.5 loops) they wander (here by ~158 deg, loop to loop, from the first
    loops on); the null-space posture holds them (its last loop within ~1.9 deg, 1.1 after
    20 s), and the end effector follows the circle in both cases."""
    drift = {}
    for posture in (False, True):
        sim = build_simulation(_short("panda", "circle", 14.0, posture=posture), "uk-arc")
        r = sim.run(14.0)
        loop = 4000  # one loop of the 4 s circle
        drift[posture] = np.rad2deg(np.linalg.norm(r.q[loop:] - r.q[:-loop], axis=1))
        assert tracking_metrics(r).rms_error < 10.0
    assert drift[False].max() > 60.0
    assert drift[True][-loop:].max() < 3.0 and drift[True].max() < 40.0


class _JointPathPose:
    """The pose of the UR5's tool along a joint path that bends the wrist through q5 = 0
    (axes 4 and 6 aligned: the full pose Jacobian loses rank), exact derivatives from the
    kinematics."""

    def __init__(self, robot):
        self.robot = robot
        self.kin = KinematicModel(robot.urdf, robot.joint_names, [robot.ee_frame])
        self.amp, self.T = math.pi / 2 + 0.4, 4.0

    def joints(self, t):
        w = 2 * math.pi / self.T
        q, qd, qdd = self.robot.home.copy(), np.zeros(6), np.zeros(6)
        q[4] += self.amp * 0.5 * (1 - math.cos(w * t))
        qd[4] = self.amp * 0.5 * w * math.sin(w * t)
        qdd[4] = self.amp * 0.5 * w * w * math.cos(w * t)
        return q, qd, qdd

    def frame(self, t):
        q, qd, qdd = self.joints(t)
        f = self.kin.update(q, qd).frame(self.robot.ee_frame)
        return f, qd, qdd


class _Position(Trajectory):
    def __init__(self, source):
        super().__init__(3)
        self.source = source

    def _fill(self, t, p, v, a):
        f, qd, qdd = self.source.frame(t)
        p[:], v[:], a[:] = f.p, f.J[:3] @ qd, f.J[:3] @ qdd + f.Jdot_qdot[:3]


class _Rotation(OrientationTarget):
    def __init__(self, source):
        self.source = source

    def evaluate(self, t):
        f, qd, qdd = self.source.frame(t)
        return OrientationPoint(f.R.copy(), f.J[3:] @ qd, f.J[3:] @ qdd + f.Jdot_qdot[3:])


@pytest.mark.slow
@pytest.mark.parametrize("name", ["uk-arc", "osc"])
def test_the_ur5_passes_its_wrist_singularity_with_a_full_pose_task(name):
    ur5 = load_robot("ur5")
    source = _JointPathPose(ur5)
    pose = Stack(PositionConstraint(ur5.ee_frame, _Position(source), 6, 20.0),
                 OrientationConstraint(ur5.ee_frame, _Rotation(source), 6, 20.0))  # fmt: skip
    sc = scenario_from_mapping({"robot": {"name": "ur5"}, "plant": {"payload_kg": 1.0},
                                "task": {"kind": "sine", "amplitude_deg": 0.0}})  # fmt: skip
    sim = build_simulation(sc, name, task=pose)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = sim.run(4.0)
    singular = [w for w in caught if issubclass(w.category, SingularityWarning)]
    assert len(singular) == 1  # warned once
    assert r.completed and np.all(np.isfinite(r.tau_cmd)) and np.all(np.isfinite(r.task.error))
    assert r.q[:, 4].min() < -1.5 and r.q[:, 4].max() > 0.3  # through q5 = 0 and out again
    m = tracking_metrics(r)
    assert m.extra["sigma_min"] < 1e-2 and r.diagnostics["sigma_min"][0, 0] > 0.1
    assert m.max_error < 30.0  # mm: the weak direction is damped, not followed blindly
    with pytest.raises(InvalidParameterError, match="needs a controller that runs its rows"):
        build_simulation(sc, "pid", task=pose)


@pytest.mark.parametrize(
    ("robot", "task", "changes", "message"),
    [
        ("panda", "line", {"size_m": 1.0, "plane": "xz"}, "crosses a joint limit: panda_joint2"),
        ("ur5", "line", {"size_m": 1.3}, "leaves the arm's reach"),
        ("panda", "plane", {"centre_m": (0.0, 0.0, 1.5)}, "cannot be reached at t = 0 s"),
        ("panda", "circle", {"size_m": 2.0}, "cannot be reached"),
    ],
)
def test_unreachable_tasks_are_refused_before_the_run(robot, task, changes, message):
    with pytest.raises(InvalidParameterError, match=message):
        build_simulation(_short(robot, task, 10.0, **changes), "uk-arc")


def test_conflicting_constraints_and_unknown_frames_are_refused():
    panda = load_robot("panda")
    f = panda.ee_frame
    both = Stack(PlaneConstraint(f, [0, 0, 1], 0.3, 7), PlaneConstraint(f, [0, 0, 1], 0.5, 7))
    from cobot_uk.kinematics import InverseKinematics

    kin = KinematicModel(panda.urdf, panda.joint_names, both.frames)
    ik = InverseKinematics(kin, both, panda.lower, panda.upper, panda.joint_names,
                           q_rest=panda.home)  # fmt: skip
    with pytest.raises(InvalidParameterError, match="constraints conflict"):
        ik.start(panda.home)
    sc = scenario_from_mapping({"robot": {"name": "panda", "frame": "gripper"},
                                "task": {"kind": "circle"}})  # fmt: skip
    with pytest.raises(UnknownNameError, match=r"unknown robot\.frame 'gripper'"):
        build_simulation(sc, "uk-arc")
