"""Extension points: module fields from the scenario, a user's arm from a URDF, frame names,
constraints of one's own and controllers by import path."""

import json
import os
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from cobot_uk.actuators.params import MODULE_FIELDS, load_modules
from cobot_uk.constraints import JointTrajectoryConstraint
from cobot_uk.constraints.base import Constraint, ConstraintTerms, check_constraint
from cobot_uk.controllers import Controller, Gains, controller_class
from cobot_uk.controllers.pid import PIDController
from cobot_uk.dynamics.model import RobotState
from cobot_uk.errors import (
    InvalidParameterError,
    ScenarioError,
    SimulationDivergedError,
    UnknownNameError,
)
from cobot_uk.robots import load_robot
from cobot_uk.robots.arms import robots_dir
from cobot_uk.robots.custom import urdf_robot
from cobot_uk.scenario import build_simulation, load_scenario, scenario_from_mapping
from cobot_uk.scenario.build import resolve_robot
from cobot_uk.trajectories import SineTrajectory
from cobot_uk.viewer.scene import RobotScene

PANDA = {"robot": {"name": "panda"}, "task": {"amplitude_deg": 10.0}}
JOINT = {"robot": {"name": "joint_module"}, "task": {"amplitude_deg": 10.0}}
XARM_PATH = robots_dir() / "xarm_description/urdf/xarm7.urdf"
XARM_URL = "package://example-robot-data/robots/xarm_description/urdf/xarm7.urdf"
XARM = {"robot": {"urdf": XARM_URL}, "task": {"amplitude_deg": 10.0}}


def _scenario(base, **sections):
    return scenario_from_mapping({**base, **sections})


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


# ------------------------------------------------------- [plant.modules] / [nominal.modules]


def _reflected(modules, ratios):
    """``N^2 (J_rotor + J_input)`` of each module at the given ratios [kg m^2]."""
    return np.array(
        [N**2 * (m.motor.J_rotor + m.reducer.J_input) for m, N in zip(modules, ratios, strict=True)]
    )


def _plant_armature(sim):
    return np.array(sim.plant.model.dof_armature)[sim.plant.dadr]


def _nominal_armature(sim):
    return np.array(sim.model.pin_model.armature)[sim.model.idx]


def _delivered_over_commanded(sim):
    """Steady joint torque over its command at rest (the drive's constants against the truth)."""
    cmd = np.array([5.0, -5.0, 5.0, 5.0, 2.0, 2.0, -2.0])
    sim.actuator.reset()
    for _ in range(20):
        out = sim.actuator.step(cmd, np.zeros(7))
    return out.tau / cmd


def test_plant_modules_change_the_truth_and_not_what_the_controllers_are_told(panda):
    assert all(m.reducer.ratio == 100.0 for m in panda.modules)  # the premise
    sim = build_simulation(_scenario(PANDA, plant={"modules": {"ratio": 120.0}}), "pid")
    np.testing.assert_allclose(_plant_armature(sim), _reflected(panda.modules, [120.0] * 7))
    np.testing.assert_allclose(_nominal_armature(sim), _reflected(panda.modules, [100.0] * 7))
    assert [m.reducer.ratio for m in sim.actuator.modules] == [120.0] * 7
    # the drive divides by the constants it is told (ratio 100): the truth gives 1.2 times more
    gains = [m.reducer.efficiency * 100.0 * m.motor.k_t for m in panda.modules]
    np.testing.assert_allclose(sim.actuator.drive_gain, gains)
    np.testing.assert_allclose(_delivered_over_commanded(sim), 1.2, rtol=1e-6)


def test_nominal_modules_reach_the_model_and_the_drive(panda):
    both = {"modules": {"ratio": 120.0}}
    sim = build_simulation(_scenario(PANDA, plant=both, nominal=both), "pid")
    np.testing.assert_allclose(_plant_armature(sim), _reflected(panda.modules, [120.0] * 7))
    np.testing.assert_allclose(_nominal_armature(sim), _reflected(panda.modules, [120.0] * 7))
    gains = [m.reducer.efficiency * 120.0 * m.motor.k_t for m in panda.modules]
    np.testing.assert_allclose(sim.actuator.drive_gain, gains)
    np.testing.assert_allclose(_delivered_over_commanded(sim), 1.0, rtol=1e-6)
    # M of the nominal model carries the new armature on its diagonal
    base = build_simulation(_scenario(PANDA), "pid")
    dM = np.diag(sim.model.update(panda.home, np.zeros(7)).M).copy()
    dM -= np.diag(base.model.update(panda.home, np.zeros(7)).M)
    np.testing.assert_allclose(
        dM,
        _reflected(panda.modules, [120.0] * 7) - _reflected(panda.modules, [100.0] * 7),
        rtol=1e-9,
    )


def test_a_per_joint_list_changes_only_its_joints(panda):
    base = build_simulation(_scenario(PANDA), "pid")
    ratio = [100.0, 100.0, 100.0, 120.0, 100.0, 100.0, 80.0]
    k_t = [m.motor.k_t for m in panda.modules]
    k_t[1] *= 1.5
    sim = build_simulation(
        _scenario(PANDA, plant={"modules": {"ratio": ratio}}, nominal={"modules": {"k_t": k_t}}),
        "pid",
    )
    changed = _plant_armature(sim) != _plant_armature(base)
    np.testing.assert_array_equal(np.flatnonzero(changed), [3, 6])
    np.testing.assert_allclose(_plant_armature(sim), _reflected(panda.modules, ratio))
    np.testing.assert_allclose(_nominal_armature(sim), _nominal_armature(base))
    gain_changed = sim.actuator.drive_gain != base.actuator.drive_gain
    np.testing.assert_array_equal(np.flatnonzero(gain_changed), [1])
    assert sim.actuator.drive_gain[1] == pytest.approx(1.5 * base.actuator.drive_gain[1])


def test_module_fields_are_set_before_the_plant_scale_factors(panda):
    plant = {"rotor_inertia_scale": 2.0, "modules": {"J_rotor": 1e-4}}
    sim = build_simulation(_scenario(PANDA, plant=plant), "pid")
    expected = [100.0**2 * 2.0 * (1e-4 + m.reducer.J_input) for m in panda.modules]
    np.testing.assert_allclose(_plant_armature(sim), expected)


@pytest.mark.parametrize("where", ["plant", "nominal"])
def test_module_override_errors_at_build(where):
    names = ", ".join(f"panda_joint{i}" for i in range(1, 8))
    with pytest.raises(
        InvalidParameterError,
        match=rf"{where}\.modules\.ratio must be one number or 7 \(one per joint: {names}\), "
        "got 6",
    ):
        build_simulation(_scenario(PANDA, **{where: {"modules": {"ratio": [100.0] * 6}}}), "pid")
    with pytest.raises(
        InvalidParameterError,
        match=rf"{where}\.modules \(joint 'panda_joint1', module 'large'\): motor\.R must be > 0, "
        r"got -1\.0",
    ):
        build_simulation(_scenario(PANDA, **{where: {"modules": {"R": -1.0}}}), "pid")
    R = [0.6] * 6 + [-0.1]
    with pytest.raises(
        InvalidParameterError,
        match=rf"{where}\.modules \(joint 'panda_joint7', module 'small'\): motor\.R must be > 0",
    ):
        build_simulation(_scenario(PANDA, **{where: {"modules": {"R": R}}}), "pid")


@pytest.mark.parametrize("where", ["plant", "nominal"])
def test_module_override_errors_at_load(where):
    allowed = ", ".join(sorted(MODULE_FIELDS))
    with pytest.raises(
        ScenarioError,
        match=rf"unknown key\(s\) 'ratioo' in {where}\.modules; allowed: {allowed}$",
    ):
        _scenario(PANDA, **{where: {"modules": {"ratioo": 1.0}}})
    with pytest.raises(ScenarioError, match=rf"{where}\.modules\.R must be a real number, got 'x'"):
        _scenario(PANDA, **{where: {"modules": {"R": "x"}}})
    with pytest.raises(ScenarioError, match=rf"{where}\.modules\.k_t\[1\] must be a real number"):
        _scenario(PANDA, **{where: {"modules": {"k_t": [0.1, "y"]}}})
    with pytest.raises(ScenarioError, match=rf"{where}\.modules must be a table of module fields"):
        _scenario(PANDA, **{where: {"modules": 3.0}})


def test_module_overrides_from_a_toml_file(tmp_path, panda):
    path = tmp_path / "ratio.toml"
    path.write_text(
        '[robot]\nname = "panda"\n[task]\namplitude_deg = 10.0\n'
        "[plant.modules]\nratio = [100, 100, 100, 120, 100, 100, 100]\n"
        "[nominal.modules]\nratio = 110.0\n"
    )
    sim = build_simulation(load_scenario(path), "pid")
    np.testing.assert_allclose(
        _plant_armature(sim), _reflected(panda.modules, [100.0] * 3 + [120.0] + [100.0] * 3)
    )
    np.testing.assert_allclose(_nominal_armature(sim), _reflected(panda.modules, [110.0] * 7))
    path.write_text(
        '[robot]\nname = "panda"\n[task]\nkind = "sine"\n[plant.modules]\nratioo = 120.0\n'
    )
    with pytest.raises(
        ScenarioError,
        match=rf"^{re.escape(str(path))}: unknown key\(s\) 'ratioo' in plant\.modules",
    ):
        load_scenario(path)


# ---------------------------------------------------------------- a user's arm: the xArm7


def _urdf_joints(path):
    """(name, effort, lower, upper, child link) of the URDF's movable joints, read directly."""
    out = []
    for j in ET.parse(path).getroot().findall("joint"):
        if j.get("type") in ("revolute", "continuous", "prismatic"):
            lim = j.find("limit")
            out.append((
                j.get("name"),
                float(lim.get("effort")),
                float(lim.get("lower")),
                float(lim.get("upper")),
                j.find("child").get("link"),
            ))  # fmt: skip
    return out


@pytest.fixture(scope="module")
def xarm():
    return urdf_robot(XARM_PATH)


@pytest.fixture(scope="module")
def xarm_sim():
    return build_simulation(_scenario(XARM), "uk-arc")


def test_xarm_joints_and_automatic_modules(xarm):
    joints = _urdf_joints(XARM_PATH)
    efforts = [e for _, e, *_ in joints]
    assert efforts == [50.0, 50.0, 30.0, 30.0, 30.0, 20.0, 20.0]  # the premise
    assert xarm.n == 7 and xarm.joint_names == tuple(name for name, *_ in joints)
    # the current limit is set so that each module delivers its joint's effort limit
    np.testing.assert_allclose(xarm.torque_limit, efforts)
    library = load_modules()
    for module, effort in zip(xarm.modules, efforts, strict=True):
        assert module.motor.i_max == pytest.approx(effort / module.joint_torque_constant)
        chosen = library[module.name]
        assert module.motor.i_max <= chosen.motor.i_max
        assert min(chosen.torque_limit, chosen.reducer.peak_torque) >= effort
        # and no smaller module of the library would have delivered it
        for other in library.values():
            if other.torque_limit < chosen.torque_limit:
                assert min(other.torque_limit, other.reducer.peak_torque) < effort
    assert len({m.name for m in xarm.modules}) > 1  # the wrist gets smaller modules


def test_xarm_default_home_and_flange(xarm):
    joints = _urdf_joints(XARM_PATH)
    lower = np.array([lo for _, _, lo, _, _ in joints])
    upper = np.array([hi for _, _, _, hi, _ in joints])
    np.testing.assert_allclose(xarm.lower, lower)
    np.testing.assert_allclose(xarm.upper, upper)
    assert np.all(xarm.home >= lower) and np.all(xarm.home <= upper)
    # joint4's zero lies 0.19 rad above its lower limit: home takes its mid-range there
    assert lower[3] == pytest.approx(-0.19198)
    expected = np.zeros(7)
    expected[3] = 0.5 * (lower[3] + upper[3])
    np.testing.assert_allclose(xarm.home, expected)
    assert xarm.flange_link == joints[-1][4] == "link7"
    assert xarm.ee_frame == xarm.flange_link
    assert urdf_robot(XARM_PATH, flange="link5").flange_link == "link5"
    with pytest.raises(UnknownNameError, match=r"unknown link 'link9'; available: .*link7"):
        urdf_robot(XARM_PATH, flange="link9")


def test_xarm_scenario_builds_and_follows_a_sine(xarm_sim):
    assert xarm_sim.robot_name == "xarm7" and xarm_sim.joint_names == tuple(
        f"joint{i}" for i in range(1, 8)
    )
    r = xarm_sim.run(0.3)
    assert r.completed and r.q.shape == (300, 7) and np.all(np.isfinite(r.q))
    assert np.ptp(r.q_ref, axis=0).min() > 0.01  # every joint is asked to move
    assert np.abs(r.q - r.q_ref).max() < 0.05


def test_xarm_pinocchio_and_mujoco_agree(xarm, xarm_sim, rng):
    plant, model = xarm_sim.plant, xarm_sim.model
    lo, hi = np.maximum(xarm.lower, -np.pi), np.minimum(xarm.upper, np.pi)
    for _ in range(3):
        q, qd = rng.uniform(lo, hi), rng.uniform(-2.0, 2.0, 7)
        plant.reset(q, qd)
        full = np.zeros((plant.model.nv, plant.model.nv))
        mujoco.mj_fullM(plant.model, plant.data, full)
        s = model.update(q, qd)
        np.testing.assert_allclose(s.M, full[np.ix_(plant.dadr, plant.dadr)], atol=1e-9, rtol=0)
        np.testing.assert_allclose(s.h, plant.data.qfrc_bias[plant.dadr], atol=1e-9, rtol=0)
    np.testing.assert_allclose(_plant_armature(xarm_sim), xarm.reflected_inertia)
    np.testing.assert_allclose(_nominal_armature(xarm_sim), xarm.reflected_inertia)


def test_a_relative_urdf_path_is_taken_from_the_scenario_file(tmp_path, monkeypatch):
    folder = tmp_path / "scenarios" / "mine"
    folder.mkdir(parents=True)
    rel = os.path.relpath(XARM_PATH, folder)
    assert not os.path.isabs(rel)
    path = folder / "xarm.toml"
    path.write_text(f'[robot]\nurdf = "{rel}"\nmodules = "tbm6025_csf17"\n[task]\n'
                    "amplitude_deg = 10.0\n")  # fmt: skip
    monkeypatch.chdir(tmp_path)  # the path is not taken from the working folder
    sc = load_scenario(path)
    assert os.path.samefile(sc.robot.urdf, XARM_PATH)
    robot = resolve_robot(sc)
    assert robot.name == "xarm7" and robot.n == 7
    assert {m.name for m in robot.modules} == {"tbm6025_csf17"}
    path.write_text('[robot]\nurdf = "no_such_arm.urdf"\n[task]\nkind = "sine"\n')
    with pytest.raises(
        ScenarioError, match=f"cannot read the URDF {re.escape(str(folder / 'no_such_arm.urdf'))}"
    ):
        resolve_robot(load_scenario(path))


MODULES_BY_JOINT = {f"joint{i}": "tbm6025_csf17" for i in range(1, 8)}


@pytest.mark.parametrize(
    ("robot", "error", "message"),
    [
        ({"urdf": XARM_URL, "modules": ["small"] * 6}, ScenarioError,
         r"robot\.modules must be one module name or 7 \(one per joint\), got 6"),
        ({"urdf": XARM_URL, "modules": {"joint1": "small", "joint2": "small"}}, ScenarioError,
         r"robot\.modules must name a module for every joint: missing \['joint3', 'joint4', "
         r"'joint5', 'joint6', 'joint7'\], not joints of the arm \[\]"),
        ({"urdf": XARM_URL, "modules": {**MODULES_BY_JOINT, "joint8": "small"}}, ScenarioError,
         r"missing \[\], not joints of the arm \['joint8'\]"),
        ({"urdf": XARM_URL, "modules": "huge"}, UnknownNameError,
         r"unknown joint module 'huge'; available: large, small, tbm6025_csf17$"),
        ({"urdf": XARM_URL, "joints": ["joint1", "joint9"]}, UnknownNameError,
         r"unknown movable joint 'joint9'; available: joint1, joint2, .*joint7$"),
        ({"name": "panda", "modules": "small"}, ScenarioError,
         r"robot\.modules goes with robot\.urdf \(a user's arm\); a registered robot takes "
         r"robot\.options"),
        ({"urdf": XARM_URL, "options": {"fixed_fingers": True}}, ScenarioError,
         r"robot\.options are for registered robots; an arm from robot\.urdf takes modules"),
        ({"urdf": "/no/such/folder/arm.urdf"}, ScenarioError,
         r"cannot read the URDF /no/such/folder/arm\.urdf: No such file"),
        ({"urdf": "package://my_arm/urdf/arm.urdf"}, ScenarioError,
         r"only package://example-robot-data/robots/\.\.\. is known"),
    ],
    ids=["list-length", "table-missing", "table-extra", "unknown-module", "unknown-joint",
         "modules-without-urdf", "options-with-urdf", "missing-file", "unknown-package"],
)  # fmt: skip
def test_user_arm_errors(robot, error, message):
    with pytest.raises(error, match=message):
        resolve_robot(_scenario(XARM, robot=robot))


# ---------------------------------------------------------------- frame names


def test_a_joint_frame_is_a_frame_for_the_scenario_and_the_viewer(panda):
    task = {"kind": "circle", "size_m": 0.05, "period_s": 2.0}
    sc = _scenario(PANDA, robot={"name": "panda", "frame": "panda_joint7"}, task=task)
    robot = resolve_robot(sc)
    assert robot.ee_frame == "panda_joint7"
    sim = build_simulation(sc, "uk-arc")
    assert sim.task.frames == ("panda_joint7",)
    r = sim.run(0.02)
    assert r.completed
    scene = RobotScene(robot)
    # the run measures and the viewer draws the same point, not the default frame's
    at_start = scene.ee_positions(r.q[:1])[0]
    np.testing.assert_allclose(r.task.position[0], at_start, atol=1e-12)
    tcp = RobotScene(panda).ee_positions(r.q[:1])[0]
    assert np.linalg.norm(tcp - at_start) > 0.05


def test_an_unknown_frame_is_refused_by_the_scenario_and_the_viewer_alike(panda):
    with pytest.raises(UnknownNameError, match=r"unknown robot\.frame 'hand'; available: ") as a:
        build_simulation(_scenario(PANDA, robot={"name": "panda", "frame": "hand"}), "pid")
    with pytest.raises(UnknownNameError, match=r"unknown frame 'hand'; available: ") as b:
        RobotScene(replace(panda, ee_frame="hand"))
    assert a.value.available == b.value.available
    pinocchio_frames = {f.name for f in pin.buildModelFromXML(panda.urdf).frames}
    assert set(a.value.available) == pinocchio_frames - {"universe"}
    assert {"panda_joint7", "panda_link7", "panda_hand_tcp"} <= set(a.value.available)


# ---------------------------------------------------------------- constraints of one's own


class _Shaped(Constraint):
    """Zero terms of chosen shapes: ``m`` rows (``None``: no attribute) on ``n`` joints."""

    def __init__(self, n, m=1, A_shape=None, b_len=None, c_value=0.0):
        self.n = n
        if m is not None:
            self.m = m
        rows = max(int(m or 1), 1)
        self.A = np.eye(*(A_shape or (rows, n)))
        self.b = np.zeros(b_len or rows)
        self.c = np.full(rows, c_value)

    def evaluate(self, state, t):
        return ConstraintTerms(self.A, self.b, self.c)


class _Posture(Constraint):
    """A weighted posture constraint, ``A = W`` (not I): ``b = -kappa W (q - target)``,
    ``c = -kappa W qdot``; ``rho = W (qdot + kappa (q - target))``."""

    def __init__(self, target, kappa=10.0):
        self.target = np.asarray(target, dtype=float)
        self.n = self.m = len(self.target)
        self.kappa = kappa
        self.W = np.diag(np.linspace(0.5, 2.0, self.n))

    def evaluate(self, state, t):
        W, k = self.W, self.kappa
        return ConstraintTerms(W, -k * W @ (state.q - self.target), -k * W @ state.qdot)


class _NanLater(_Posture):
    """Non-finite ``c`` from ``t = 0.005`` s on."""

    def evaluate(self, state, t):
        A, b, c = super().evaluate(state, t)
        return ConstraintTerms(A, b, c * np.nan if t >= 0.005 else c)


@pytest.mark.parametrize(
    ("base", "kwargs", "message"),
    [
        (JOINT, {"n": 1, "m": None},
         r"constraint _Shaped: m \(number of rows\) must be an integer attribute, got None"),
        (JOINT, {"n": 1, "m": 0},
         r"constraint _Shaped: needs m >= 1 rows, got m = 0"),
        (PANDA, {"n": 7, "A_shape": (1, 8)},
         r"constraint _Shaped: expected A of shape \(1, 7\), got \(1, 8\)"),
        (JOINT, {"n": 1, "b_len": 2},
         r"constraint _Shaped: expected b of shape \(1,\), got \(2,\)"),
        (PANDA, {"n": 7, "c_value": np.inf}, r"constraint _Shaped: c is not finite at t = 0$"),
        (PANDA, {"n": 8}, r"constraint _Shaped acts on n = 8 joints, the robot has 7"),
        (JOINT, {"n": 2}, r"constraint _Shaped acts on n = 2 joints, the robot has 1"),
    ],
    ids=["no-m", "m-0", "A-shape", "b-shape", "c-not-finite", "n-panda", "n-joint-module"],
)  # fmt: skip
def test_a_malformed_constraint_is_refused_before_any_step(base, kwargs, message):
    with pytest.raises(InvalidParameterError, match=message):
        build_simulation(_scenario(base), "uk-arc", task=_Shaped(**kwargs)).run(0.01)


def test_the_runner_checks_the_task_at_its_first_step(panda):
    """A task swapped in after the build's check is checked by the run itself, at step 0."""
    for controller in ("uk-arc", "pid"):
        sim = build_simulation(_scenario(PANDA), controller)
        sim.task = _Shaped(7, A_shape=(1, 8))
        with pytest.raises(
            InvalidParameterError, match=r"expected A of shape \(1, 7\), got \(1, 8"
        ):
            sim.run(0.01)
    # (pid: the uk-* controllers size their log from task.m before the first step)
    sim.task = _Shaped(7, m=None)
    with pytest.raises(InvalidParameterError, match=r"m \(number of rows\) must be an integer"):
        sim.run(0.01)
    bare = _Shaped(7)
    del bare.n
    sim.task = bare
    with pytest.raises(InvalidParameterError, match=r"n \(number of joints\) must be an integer"):
        sim.run(0.01)


def test_check_every_step_finds_terms_that_go_bad_later(panda):
    sim = build_simulation(_scenario(PANDA), "uk-arc", task=_NanLater(panda.home))
    with pytest.raises(SimulationDivergedError, match="torque command became non-finite"):
        sim.run(0.01)  # by default only the first step is checked
    sim.check_every_step = True
    with pytest.raises(InvalidParameterError, match=r"_NanLater: c is not finite at t = 0\.005$"):
        sim.run(0.01)


def test_check_constraint_names_what_it_expected():
    with pytest.raises(InvalidParameterError, match=r"acts on n = 2 joints, the robot has 3"):
        check_constraint(_Shaped(2), RobotState(3))
    with pytest.raises(InvalidParameterError, match=r"m \(number of rows\) .* got True"):
        check_constraint(_Shaped(3, m=True), RobotState(3))

    class Pair(_Shaped):
        def evaluate(self, state, t):
            return self.A, self.b

    with pytest.raises(InvalidParameterError, match=r"must return ConstraintTerms\(A, b, c\)"):
        check_constraint(Pair(3), RobotState(3))
    check_constraint(_Posture(np.zeros(3)), RobotState(3))  # a well-formed one passes


def test_a_general_constraint_is_followed_and_its_residual_measured(panda):
    con = _Posture(panda.home + 0.05)
    sim = build_simulation(_scenario(PANDA), "uk-arc", task=con)
    assert sim.task is con
    r = sim.run(0.3)
    assert r.completed and r.task.error.shape == (300, 0)  # no rows' error: the residual only
    rho = (con.W @ (r.qdot + con.kappa * (r.q - con.target)).T).T
    np.testing.assert_allclose(r.task.residual, np.linalg.norm(rho, axis=1), rtol=1e-9)
    assert r.task.residual[-1] < 0.25 * r.task.residual[0]


def test_a_constraint_without_n_is_refused_with_a_message_by_the_build():
    bare = _Shaped(1)
    del bare.n
    with pytest.raises(InvalidParameterError, match=r"n \(number of joints\) must be an integer"):
        build_simulation(_scenario(JOINT), "uk-arc", task=bare)


def test_a_constraint_without_a_joint_reference_runs_on_the_single_joint_robot(joint_robot):
    """The measurement's frame on a one-joint model (Pinocchio's 6 x 1 Jacobians)."""
    con = _Posture(joint_robot.home + 0.05)
    r = build_simulation(_scenario(JOINT), "uk-arc", task=con).run(0.1)
    assert r.completed
    rho = con.W[0, 0] * (r.qdot[:, 0] + con.kappa * (r.q[:, 0] - con.target[0]))
    np.testing.assert_allclose(r.task.residual, np.abs(rho), rtol=1e-9, atol=1e-12)
    assert r.task.residual[-1] < 0.5 * r.task.residual[0]


def test_a_constraint_factory_gets_the_robot(joint_robot):
    seen = []

    def factory(robot):
        seen.append(robot)
        traj = SineTrajectory(robot.home, [0.2] * robot.n, [1.0] * robot.n)
        return JointTrajectoryConstraint(traj, 10.0)

    sim = build_simulation(_scenario(JOINT), "uk-arc", task=factory)
    assert [r.name for r in seen] == ["joint_module"] and seen[0].n == 1
    assert isinstance(sim.task, JointTrajectoryConstraint)
    r = sim.run(0.3)
    assert r.completed
    t = np.arange(300) * sim.dt
    np.testing.assert_allclose(r.q_ref[:, 0], sim.task.trajectory.sample(t).q[:, 0])
    assert np.abs(r.q - r.q_ref).max() < 0.05


def hold_posture(robot, offset_deg=2.0, kappa=10.0):
    """A scenario's custom constraint (``task.constraint``): hold home + ``offset_deg``."""
    return _Posture(robot.home + np.deg2rad(offset_deg), kappa)


def test_a_scenario_names_its_custom_constraint_by_import_path(panda):
    task = {"kind": "custom", "constraint": f"{__name__}:hold_posture", "initial_offset_deg": 1.0,
            "constraint_options": {"offset_deg": 3.0, "kappa": 8.0}}  # fmt: skip
    sim = build_simulation(_scenario(PANDA, task=task), "uk-arc")
    assert isinstance(sim.task, _Posture) and sim.task.kappa == 8.0
    np.testing.assert_allclose(sim.task.target, panda.home + np.deg2rad(3.0))
    np.testing.assert_allclose(sim.q0, panda.home + np.deg2rad(1.0))  # home + the offset
    r = sim.run(0.2)
    assert r.completed and r.task.residual[-1] < 0.5 * r.task.residual[0]
    task["constraint_options"] = {"offset": 3.0}
    with pytest.raises(ScenarioError, match=r"task\.constraint 'tests\.test_extension:"
                       r"hold_posture': .*'offset'.*\['offset'\]"):  # fmt: skip
        build_simulation(_scenario(PANDA, task=task), "uk-arc")


def test_a_custom_task_that_cannot_be_imported():
    sc = _scenario(JOINT, task={"kind": "custom", "constraint": "tests_nonexistent.mod:f"})
    with pytest.raises(
        ScenarioError,
        match=r"task\.constraint 'tests_nonexistent\.mod:f': cannot import module "
        r"'tests_nonexistent\.mod' .*Python path",
    ):
        build_simulation(sc, "uk-arc")
    sc = _scenario(JOINT, task={"kind": "custom", "constraint": "cobot_uk.constraints:nothing"})
    with pytest.raises(ScenarioError, match=r"module 'cobot_uk\.constraints' has no 'nothing'"):
        build_simulation(sc, "uk-arc")


@pytest.mark.parametrize(
    ("task", "message"),
    [
        ({"kind": "custom"}, r"kind 'custom' needs it; got kind 'custom', constraint None"),
        ({"constraint": "my.mod:f"}, r"goes with task\.kind = 'custom'.*got kind 'sine'"),
        ({"kind": "step", "constraint": "my.mod:f"}, r"got kind 'step', constraint 'my\.mod:f'"),
        ({"kind": "custom", "constraint": "my_factory"},
         r"task\.constraint must be an import path 'package\.module:factory', got 'my_factory'"),
    ],
    ids=["no-constraint", "no-kind", "other-kind", "not-a-path"],
)  # fmt: skip
def test_custom_task_fields_are_checked_at_load(task, message):
    with pytest.raises(ScenarioError, match=message):
        _scenario(JOINT, task=task)


# ---------------------------------------------------------------- controllers by import path


@dataclass(frozen=True)
class NoGains(Gains):
    pass


class GravityOnly(Controller):
    """A user's controller: gravity compensation of the nominal model, nothing else."""

    name = "gravity-only"
    Gains = NoGains

    def compute(self, state, t, task):
        self._tau[:] = state.G
        return self._tau


class Limp(GravityOnly):
    name = "limp"

    def compute(self, state, t, task):
        self._tau[:] = 0.0
        return self._tau


def test_controllers_by_import_path(panda):
    assert controller_class("cobot_uk.controllers.pid:PIDController") is PIDController
    gains = {"controllers": {"cobot_uk.controllers.pid:PIDController": {"bandwidth": 7.0}}}
    sim = build_simulation(_scenario(PANDA, **gains), "cobot_uk.controllers.pid:PIDController")
    assert isinstance(sim.controller, PIDController) and sim.controller.gains.bandwidth == 7.0
    with pytest.raises(ScenarioError, match=r"unknown key\(s\) 'kq' in controllers\.cobot_uk"):
        _scenario(PANDA, controllers={"cobot_uk.controllers.pid:PIDController": {"kq": 1.0}})
    # a class of one's own is run: gravity compensation holds the arm, no torque lets it fall
    held = build_simulation(_scenario(PANDA), f"{__name__}:GravityOnly").run(0.3)
    fell = build_simulation(_scenario(PANDA), f"{__name__}:Limp").run(0.3)
    assert np.abs(held.q - held.q[0]).max() < 0.03 < 0.1 < np.abs(fell.q - fell.q[0]).max()


@pytest.mark.parametrize(
    ("path", "error", "message"),
    [
        ("cobot_uk.constraints.base:Constraint", ScenarioError,
         r"controller 'cobot_uk\.constraints\.base:Constraint': <class .*Constraint'> is not a "
         r"subclass of cobot_uk\.controllers\.Controller"),
        ("numpy:pi", ScenarioError, r"3\.14.* is not a subclass of cobot_uk\.controllers"),
        ("cobot_uk.controllers.base:Controller", ScenarioError, r"the class must set 'name'"),
        ("cobot_uk.controllers.pid:PIDControl", ScenarioError,
         r"controller 'cobot_uk\.controllers\.pid:PIDControl': module 'cobot_uk\.controllers\.pid' "
         r"has no 'PIDControl'"),
        ("tests_nonexistent.mod:C", ScenarioError,
         r"cannot import module 'tests_nonexistent\.mod' \(No module named 'tests_nonexistent'\)"),
        ("cobot_uk.controllers.pid:", ScenarioError, r"expected an import path 'package\.module"),
        ("uk-ark", UnknownNameError, r"unknown controller 'uk-ark'; available: .*uk-arc"),
    ],
    ids=["not-a-controller", "not-a-class", "no-name", "no-attribute", "no-module",
         "empty-name", "unknown-name"],
)  # fmt: skip
def test_controller_import_path_errors(path, error, message):
    with pytest.raises(error, match=message):
        controller_class(path)


# ------------------------------------------- a user's code failing where it is imported or built

# modules of a user's own, each written into a folder on the Python path by the test that names
# it; each test gives its modules names of their own (a module once imported stays imported)
_USER_CONTROLLER = """
from dataclasses import dataclass

from cobot_uk.controllers import Controller, Gains


@dataclass(frozen=True)
class G(Gains):
    kp: float = 1.0

    def __post_init__(self):
        if self.kp < 0:
            raise ValueError(f"kp must be >= 0, got {self.kp}")


class Abstract(Controller):
    name = "abstract"
    Gains = G


class Fails(Controller):
    name = "fails"
    Gains = G

    def __init__(self, context, gains=None):
        super().__init__(context, gains)
        raise ValueError("no torque table for this arm")

    def compute(self, state, t, task):
        return state.G


class Good(Fails):
    name = "good"

    def __init__(self, context, gains=None):
        Controller.__init__(self, context, gains)


class Plain(Controller):
    name = "plain"
    Gains = G

    def compute(self, state, t, task):
        return state.G
"""
_USER_CONSTRAINT = """
import sys

import numpy as np

from cobot_uk.constraints.base import Constraint, ConstraintTerms
from cobot_uk.robots import load_robot


class NoEvaluate(Constraint):
    def __init__(self, robot):
        self.m, self.n = 1, robot.n


class EvaluateFails(NoEvaluate):
    def evaluate(self, state, t):
        return ConstraintTerms(np.ones((1, self.n)), np.zeros(1), {}["rows"])


class BadReference(NoEvaluate):
    def evaluate(self, state, t):
        return ConstraintTerms(np.ones((1, self.n)), np.zeros(1), np.zeros(1))

    def joint_reference(self, t):
        return "home"


class WrongN(EvaluateFails):
    def __init__(self, robot):
        self.m, self.n = 1, robot.n + 1


def factory_fails(robot, gain=1.0):
    raise ZeroDivisionError(f"gain {gain} for {robot.n} joints")


def returns_a_number(robot):
    return 42


def exits(robot):
    sys.exit(3)


def unknown_robot(robot):
    return load_robot("pandaa")
"""


def _write_modules(folder, monkeypatch, **modules):
    for name, text in modules.items():
        (folder / f"{name}.py").write_text(text)
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.setattr("sys.dont_write_bytecode", True)


def _line_of(folder, module, text):
    """The line (from 1) of ``module``'s file that holds ``text``."""
    lines = (folder / f"{module}.py").read_text().splitlines()
    return next(k for k, line in enumerate(lines, start=1) if text in line)


@pytest.mark.parametrize(
    ("source", "text", "message"),
    [
        ("x = 1\ndef f(:\n    pass\n", "def f(:",
         r"importing module '{m}' raised SyntaxError: .*\({f}, line {n}\)$"),
        ("import numpy\nVALUE = 1\nraise RuntimeError('boom at import')\n", "raise",
         r"importing module '{m}' raised RuntimeError: boom at import \({f}, line {n}, in "
         r"<module>\)$"),
        ("import os\nimport tests_not_installed_anywhere\n", "import tests_not",
         r"importing module '{m}' raised ModuleNotFoundError: No module named "
         r"'tests_not_installed_anywhere' \({f}, line {n}, in <module>\)$"),
        ("import sys\nsys.exit(4)\n", "sys.exit",
         r"importing module '{m}' raised SystemExit: exit status 4 \({f}, line {n}, in "
         r"<module>\)$"),
        ("import numpy as np\nTABLE = np.zeros(3)[5]\n", "TABLE",
         r"importing module '{m}' raised IndexError: index 5 is out of bounds .*\({f}, line {n}, "
         r"in <module>\)$"),
        ("class Halt(BaseException):\n    pass\n\nraise Halt('stop')\n", "raise Halt",
         r"importing module '{m}' raised Halt: stop \({f}, line {n}, in <module>\)$"),
        ("def __getattr__(name):\n    raise KeyError(name)\n", "raise KeyError",
         r"reading 'C' of module '{m}' raised KeyError: 'C' \({f}, line {n}, in __getattr__\)$"),
    ],
    ids=["syntax-error", "raises-at-import", "its-import-fails", "exits-at-import",
         "numpy-raises-at-import", "a-base-exception-of-its-own", "getattr-raises"],
)  # fmt: skip
def test_a_module_that_fails_at_import_is_named_with_its_line(source, text, message, tmp_path,
                                                              monkeypatch, request):  # fmt: skip
    module = "userfail_" + re.sub(r"\W", "_", request.node.callspec.id)
    _write_modules(tmp_path, monkeypatch, **{module: source})
    expected = message.format(m=module, f=re.escape(str(tmp_path / f"{module}.py")),
                              n=_line_of(tmp_path, module, text))  # fmt: skip
    with pytest.raises(ScenarioError, match=rf"^controller '{module}:C': {expected}") as err:
        controller_class(f"{module}:C")
    assert "\n" not in str(err.value)
    # the same module named as a scenario's constraint: the same line, named by its field
    sc = _scenario(JOINT, task={"kind": "custom", "constraint": f"{module}:C"})
    with pytest.raises(ScenarioError, match=rf"^task\.constraint '{module}:C': {expected}"):
        build_simulation(sc, "uk-arc")


def test_ctrl_c_while_a_users_module_is_imported_is_not_taken_for_its_failure(
    tmp_path, monkeypatch
):
    _write_modules(tmp_path, monkeypatch, userfail_ctrl_c="raise KeyboardInterrupt\n")
    with pytest.raises(KeyboardInterrupt):
        controller_class("userfail_ctrl_c:C")


def test_a_module_that_is_not_found_is_still_said_to_be_off_the_python_path(tmp_path, monkeypatch):
    # a module found, whose own import fails, is not "off the path" (above); this one is
    with pytest.raises(
        ScenarioError,
        match=r"cannot import module 'userfail_absent\.sub' "
        r"\(No module named 'userfail_absent'\); is it on the Python path",
    ):
        controller_class("userfail_absent.sub:C")


@pytest.mark.parametrize(
    ("cls", "expected"),
    [
        (
            "Abstract",
            r"^controller '{m}:Abstract': Abstract does not define compute \(a "
            r"Controller implements compute\(state, t, task\)",
        ),
        (
            "Fails",
            r"^controllers?\.?.*'?{m}:Fails'?: Fails\(context, gains\) raised ValueError: no "
            r"torque table for this arm \({f}, line {n}, in __init__\)$",
        ),
    ],
    ids=["abstract", "init-raises"],
)
def test_a_controller_that_cannot_be_made_is_named_with_its_line(cls, expected, tmp_path,
                                                                 monkeypatch, request):  # fmt: skip
    module = "userctl_" + request.node.callspec.id.replace("-", "_")
    _write_modules(tmp_path, monkeypatch, **{module: _USER_CONTROLLER})
    expected = expected.format(m=module, f=re.escape(str(tmp_path / f"{module}.py")),
                               n=_line_of(tmp_path, module, "no torque table"))  # fmt: skip
    with pytest.raises(ScenarioError, match=expected):
        build_simulation(_scenario(JOINT), f"{module}:{cls}")


def test_a_users_gains_check_failing_names_the_gains_table_and_its_line(tmp_path, monkeypatch):
    _write_modules(tmp_path, monkeypatch, usergains=_USER_CONTROLLER)
    path = re.escape(str(tmp_path / "usergains.py"))
    line = _line_of(tmp_path, "usergains", "kp must be")
    with pytest.raises(ScenarioError, match=rf"controllers\.usergains:Good: G\(\*\*gains\) raised "
                       rf"ValueError: kp must be >= 0, got -1\.0 \({path}, line {line}, in "
                       r"__post_init__\)"):  # fmt: skip
        _scenario(JOINT, controllers={"usergains:Good": {"kp": -1.0}})
    # the gains built by the library within the user's own __init__: named once, innermost
    with pytest.raises(ScenarioError, match=rf"^controllers\.good: G\(\*\*gains\) raised "
                       rf"ValueError: kp must be >= 0, got -1\.0 \({path}, line {line}, in "
                       r"__post_init__\)$"):  # fmt: skip
        build_simulation(_scenario(JOINT), "usergains:Good", gains={"kp": -1.0})
    sim = build_simulation(_scenario(JOINT, controllers={"usergains:Good": {"kp": 2.0}}),
                           "usergains:Good")  # fmt: skip
    assert sim.controller.gains.kp == 2.0  # a good one is built


@pytest.mark.parametrize(
    ("name", "options", "expected"),
    [
        ("NoEvaluate", {}, r"NoEvaluate does not define evaluate \(a Constraint implements "
                           r"evaluate\(state, t\)"),
        ("EvaluateFails", {}, r"EvaluateFails\.evaluate\(state, 0\.0\) raised KeyError: 'rows' "
                              r"\({f}, line {n}, in evaluate\)$"),
        ("factory_fails", {"gain": 2.0}, r"calling factory_fails\(robot, \*\*task\."
         r"constraint_options\) raised ZeroDivisionError: gain 2\.0 for 1 joints \({f}, line {n}, "
         r"in factory_fails\)$"),
        ("factory_fails", {"gian": 2.0}, r"got an unexpected keyword argument 'gian' \(task\."
                                         r"constraint_options: \['gian'\]\)"),
        ("WrongN", {}, r": constraint WrongN acts on n = 2 joints, the robot has 1$"),
        ("BadReference", {}, r": constraint BadReference: joint_reference\(0\.0\) must return "
                             r"None \(no joint reference\) or a TrajectoryPoint whose q holds 1 "
                             r"finite joint positions, got 'home'$"),
        ("returns_a_number", {}, r"its factory returned int 42, not a cobot_uk\.constraints\."
                                 r"Constraint$"),
        ("exits", {}, r"raised SystemExit: exit status 3 \({f}, line {n}, in exits\)$"),
        ("unknown_robot", {}, r"raised UnknownNameError: unknown robot 'pandaa'; available: .* "
                              r"\({f}, line {n}, in unknown_robot\)$"),
    ],
    ids=["abstract", "evaluate-raises", "factory-raises", "wrong-option", "wrong-n",
         "bad-reference", "returns-a-number", "exits", "raises-the-librarys-error"],
)  # fmt: skip
def test_a_custom_constraint_that_fails_at_build_is_named_with_its_line(name, options, expected,
                                                                        tmp_path, monkeypatch,
                                                                        request):  # fmt: skip
    module = "usercon_" + request.node.callspec.id.replace("-", "_")
    _write_modules(tmp_path, monkeypatch, **{module: _USER_CONSTRAINT})
    marks = {"EvaluateFails": '{}["rows"]', "factory_fails": "raise ZeroDivisionError",
             "exits": "sys.exit(3)", "unknown_robot": 'load_robot("pandaa")'}  # fmt: skip
    n = _line_of(tmp_path, module, marks[name]) if name in marks else 0
    expected = expected.format(f=re.escape(str(tmp_path / f"{module}.py")), n=n)
    task = {"kind": "custom", "constraint": f"{module}:{name}", "constraint_options": options}
    errors = (ScenarioError, InvalidParameterError)  # the user's code's / the library's check's
    with pytest.raises(errors, match=rf"^task\.constraint '{module}:{name}'.*{expected}"):
        build_simulation(_scenario(JOINT, task=task), "uk-arc")


def test_the_librarys_own_check_of_a_users_class_is_not_blamed_on_the_user(tmp_path, monkeypatch):
    # an unknown gain of a user's class is the library's message, as for its own controllers
    _write_modules(tmp_path, monkeypatch, userkeys=_USER_CONTROLLER)
    with pytest.raises(ScenarioError, match=r"^unknown key\(s\) 'kq' in controllers\.plain"):
        build_simulation(_scenario(JOINT), "userkeys:Plain", gains={"kq": 1.0})
    # raised through the user's own __init__: the library's message, at the user's line
    line = _line_of(tmp_path, "userkeys", "Controller.__init__(self")
    with pytest.raises(ScenarioError, match=r"^controller 'userkeys:Good': Good\(context, gains\) "
                       r"raised ScenarioError: unknown key\(s\) 'kq' in controllers\.good.*"
                       rf"userkeys\.py, line {line}, in __init__\)$"):  # fmt: skip
        build_simulation(_scenario(JOINT), "userkeys:Good", gains={"kq": 1.0})


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--controller", "usercli:Fails"],
         ("controller 'usercli:Fails'", "raised ValueError: no torque table", "usercli.py, line")),
        (["--controller", "usercli:Abstract"], ("usercli:Abstract", "does not define compute")),
        (["--task", "custom", "--constraint", "usercli:factory_fails", "--controller",
          "uk-arc"], ("task.constraint 'usercli:factory_fails'", "ZeroDivisionError",
                      "usercli.py, line")),
        (["--task", "custom", "--constraint", "usercli:EvaluateFails", "--controller",
          "uk-arc"], ("EvaluateFails.evaluate(state, 0.0) raised KeyError",)),
    ],
    ids=["controller-init", "controller-abstract", "constraint-factory", "constraint-evaluate"],
)  # fmt: skip
def test_a_users_code_failing_at_build_exits_2_with_one_line_and_writes_nothing(
    argv, expected, tmp_path, monkeypatch, capsys, request
):
    from cobot_uk.cli.run_arm import main

    mods = tmp_path / "mods"
    mods.mkdir()
    tag = request.node.callspec.id.replace("-", "_")  # modules of this case's own
    argv = [a.replace("usercli", f"usercli_{tag}") for a in argv]
    expected = [e.replace("usercli", f"usercli_{tag}") for e in expected]
    _write_modules(mods, monkeypatch, **{f"usercli_{tag}": _USER_CONTROLLER + _USER_CONSTRAINT})
    monkeypatch.chdir(tmp_path)
    code = main(["--robot", "joint_module", "--duration", "0.2", "--no-plots", "--no-animation",
                 *argv, "--out", "out"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err, err
    (line,) = [ln for ln in err.splitlines() if ln.startswith("error:")]
    for part in expected:
        assert part in line, (part, line)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mods"]  # no out/, no lock


def test_a_campaign_of_a_controller_that_fails_at_import_exits_2_and_writes_nothing(
    tmp_path, monkeypatch, capsys
):
    from cobot_uk.cli.campaign import main

    _write_modules(tmp_path, monkeypatch, usercamp="raise RuntimeError('no licence')\n")
    code = main(["--controllers", "usercamp:C", "--samples", "2", "--duration", "0.2",
                 "--out", str(tmp_path / "camp")])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err, err
    assert "controller 'usercamp:C': importing module 'usercamp' raised RuntimeError: no " \
           "licence" in err and "usercamp.py, line 1" in err  # fmt: skip
    assert not (tmp_path / "camp").exists()


# ---- a user's constraint failing during the run: a failed run of that controller ------------

_CHANGING_CONSTRAINT = """
import numpy as np

from cobot_uk.constraints.base import Constraint, ConstraintTerms


class Grows(Constraint):
    '''Holds the joint; from t = 0.01 s on its evaluate gives one row more.'''

    def __init__(self, robot):
        self.m, self.n = robot.n, robot.n

    def evaluate(self, state, t):
        if t > 0.01:
            self.m = self.n + 1
        return ConstraintTerms(np.eye(self.m, self.n), np.zeros(self.m), np.zeros(self.m))


class Raises(Grows):
    def evaluate(self, state, t):
        if t > 0.01:
            raise ValueError("no terms here")
        return super().evaluate(state, t)


class WrongShape(Grows):
    def evaluate(self, state, t):
        if t > 0.01:
            return ConstraintTerms(np.eye(self.n), np.zeros(self.n), np.zeros(3))
        return super().evaluate(state, t)


class GrowsAtOnce(Grows):
    '''Its first evaluate (the build's check) adds a row, its terms of the new size.'''

    def evaluate(self, state, t):
        self.m = self.n + 1
        return ConstraintTerms(np.ones((1, self.n)), np.zeros(1), np.zeros(1))
"""


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("Grows", "its m, n changed from (1, 1) to (2, 1) during the run; a constraint's rows m "
                  "and joints n are fixed once it is built (evaluate returning A of shape (1, 1) "
                  "and b, c of shape (1,) at every step)"),
        ("Raises", "its evaluate raised ValueError: no terms here (at {f}:"),
        ("WrongShape", "constraint WrongShape: expected c of shape (1,), got (3,)"),
    ],
    ids=["m-changes", "evaluate-raises", "wrong-shape"],
)  # fmt: skip
def test_a_users_constraint_failing_during_the_run_is_a_failed_run_naming_it(
    name, expected, tmp_path, monkeypatch, capsys, request
):
    from cobot_uk.cli.run_arm import main

    tag = request.node.callspec.id.replace("-", "_")
    module = f"userrun_{tag}"
    _write_modules(tmp_path, monkeypatch, **{module: _CHANGING_CONSTRAINT})
    out = tmp_path / "out"
    code = main(["--robot", "joint_module", "--task", "custom", "--constraint", f"{module}:{name}",
                 "--controller", "uk-arc,uk-arc-bl", "--duration", "0.05", "--no-plots",
                 "--no-animation", "--out", str(out)])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 1 and "Traceback" not in err, err
    (line,) = [ln for ln in err.splitlines() if ln.startswith("error:")]
    expected = expected.format(f=tmp_path / f"{module}.py")
    for controller in ("uk-arc", "uk-arc-bl"):  # each a failed run, at the step it failed
        assert (f"{controller}: task.constraint '{module}:{name}' failed at t = 0.0110 s "
                f"(step 11) under controller '{controller}' on 'joint_module': {expected}"
                in line), line  # fmt: skip
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["status"] == "incomplete" and list(doc["controllers"]) == ["uk-arc", "uk-arc-bl"]
    for entry in doc["controllers"].values():  # the partial logs kept, said in metrics.json
        assert entry["completed"] is False and entry["steps"] == 11 and expected in entry["message"]
    assert "failed: task.constraint" in (out / "INCOMPLETE").read_text()


def test_a_users_constraint_whose_first_evaluate_changes_m_is_refused_at_build(
    tmp_path, monkeypatch
):
    _write_modules(tmp_path, monkeypatch, userbuild=_CHANGING_CONSTRAINT)
    task = {"kind": "custom", "constraint": "userbuild:GrowsAtOnce"}
    expected = (r"^task\.constraint 'userbuild:GrowsAtOnce'.*constraint GrowsAtOnce: its "
                r"evaluate\(state, 0\.0\) changed m, n from \(1, 1\) to \(2, 1\); a "
                r"constraint's rows m and joints n are fixed")  # fmt: skip
    with pytest.raises(InvalidParameterError, match=expected):
        build_simulation(_scenario(JOINT, task=task), "uk-arc")


NO_SUPER = """
from cobot_uk.controllers.pid import PIDController


class NoSuper(PIDController):
    name = "nosuper"

    def __init__(self, context, gains=None):  # forgets super().__init__(context, gains)
        self.extra = 1
"""


def test_a_users_controller_that_skips_the_base_init_is_bad_input(tmp_path, monkeypatch):
    """Its run would fail later on a missing attribute ("unexpected AttributeError", exit 1):
    refused as it is built, naming the controller and what to call."""
    (tmp_path / "nosuper_ctl.py").write_text(NO_SUPER)
    monkeypatch.syspath_prepend(str(tmp_path))
    sc = scenario_from_mapping({"robot": {"name": "joint_module"}, "task": {"kind": "sine"}})
    with pytest.raises(InvalidParameterError, match=re.escape(
            "controllers.nosuper_ctl:NoSuper: its __init__ did not call super().__init__(context, "
            "gains)")):  # fmt: skip
        build_simulation(sc, "nosuper_ctl:NoSuper")


# ------------------------------- a user's controller failing in a run: a failed run, named once

_IN_A_RUN = """
import enum
import pathlib
from dataclasses import dataclass

import numpy as np

from cobot_uk.controllers.pid import PIDController, PIDGains
from cobot_uk.errors import ControllerError, InvalidParameterError, ScenarioError


class NoStr(Exception):
    def __str__(self):
        return 1 / 0


class Late(PIDController):  # fails from t = 0.1 s (step 100) on, where FAILS says
    name = "late"
    RAISE = None  # what compute / reset / diagnostics raises
    FAILS = "compute"

    def reset(self):
        super().reset()
        self._t = 0.0
        if self.FAILS == "reset":
            raise self.RAISE

    def compute(self, state, t, task):
        self._t = t
        if self.FAILS == "compute" and t >= 0.1 - 1e-9:
            raise self.RAISE
        return super().compute(state, t, task)

    def diagnostics(self):
        if self.FAILS == "diagnostics" and self._t >= 0.1 - 1e-9:
            raise self.RAISE
        return {}


class ComputeScenarioError(Late):
    RAISE = ScenarioError("my table has no row for this arm")


class ComputeInvalidParameter(Late):
    RAISE = InvalidParameterError("my gain schedule ran out")


class ComputeControllerError(Late):
    RAISE = ControllerError("my own controller error")


class ResetScenarioError(Late):
    RAISE, FAILS = ScenarioError("no calibration"), "reset"


class DiagnosticsInvalidParameter(Late):
    RAISE, FAILS = InvalidParameterError("no estimate"), "diagnostics"


class ComputeNoStr(Late):
    RAISE = NoStr()


def _made(name, raised):  # a class made by type() in a factory: its module reads 'abc'
    def compute(self, state, t, task):
        if t >= 0.1 - 1e-9:
            raise raised
        return PIDController.compute(self, state, t, task)

    return type(name, (PIDController,), {"compute": compute, "name": "late"})


MadeScenarioError = _made("MadeScenarioError", ScenarioError("made in a factory"))


class InitNoStr(PIDController):
    name = "initnostr"

    def __init__(self, context, gains=None):
        raise NoStr()


class Declares(PIDController):  # declares one diagnostic 'x' of 1 component
    name = "declares"
    SIZES, UNITS, RETURNS = {"x": 1}, {}, None

    def diagnostic_sizes(self, task):
        if isinstance(self.SIZES, Exception):
            raise self.SIZES
        return self.SIZES

    def diagnostic_units(self, task):
        return self.UNITS

    def compute(self, state, t, task):
        self._t = t
        return super().compute(state, t, task)

    def diagnostics(self):
        if self.RETURNS is not None and self._t >= 0.1 - 1e-9:
            return self.RETURNS
        return {"x": np.zeros(1)}


class SizesRaise(Declares):
    SIZES = ValueError("no sizes")


class SizesNegative(Declares):
    SIZES = {"x": -1}


class SizesBool(Declares):
    SIZES = {"x": True}


class SizesList(Declares):
    SIZES = [("x", 1)]


class UnitsNumber(Declares):
    UNITS = {"x": 5}


class UnitsUndeclared(Declares):
    UNITS = {"y": "m"}


class UnitsTooMany(Declares):
    UNITS = {"x": ["m", "m"]}


class ReturnsText(Declares):
    RETURNS = "nope"


class ReturnsUndeclared(Declares):
    RETURNS = {"y": np.zeros(1)}


class ReturnsTooLong(Declares):
    RETURNS = {"x": np.zeros(5)}


class ReturnsText2(Declares):
    RETURNS = {"x": np.array(["a"])}


class Mode(enum.Enum):
    FAST = "fast"


@dataclass(frozen=True)
class PathGains(PIDGains):
    table: object = pathlib.Path("/tmp/table.csv")


@dataclass(frozen=True)
class EnumGains(PIDGains):
    mode: object = Mode.FAST


@dataclass(frozen=True)
class CallableGains(PIDGains):
    schedule: object = abs


class PathDefault(PIDController):
    name = "pathdefault"
    Gains = PathGains


class EnumDefault(PIDController):
    name = "enumdefault"
    Gains = EnumGains


class CallableDefault(PIDController):
    name = "callabledefault"
    Gains = CallableGains
"""


def _run_users(tmp_path, monkeypatch, capsys, module, controllers, *extra):
    from cobot_uk.cli.run_arm import main

    mods = tmp_path / "mods"
    mods.mkdir(exist_ok=True)
    _write_modules(mods, monkeypatch, **{module: _IN_A_RUN})
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("COBOT_UK_COMPILED", "0")  # pid's run too: no kernels compiled
    code = main(["--robot", "joint_module", "--duration", "0.2", "--no-plots", "--no-animation",
                 "--controller", controllers, *extra, "--out", "out"])  # fmt: skip
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1, err
    return code, lines[0]


@pytest.mark.parametrize(
    ("name", "method", "raised", "t"),
    [
        ("ComputeScenarioError", "compute", "ScenarioError: my table has no row", "0.1000"),
        ("ComputeInvalidParameter", "compute", "InvalidParameterError: my gain schedule", "0.1000"),
        ("ComputeControllerError", "compute", "ControllerError: my own controller error",
         "0.1000"),
        ("ResetScenarioError", "reset", "ScenarioError: no calibration", "0.0000"),
        ("DiagnosticsInvalidParameter", "diagnostics", "InvalidParameterError: no estimate",
         "0.1000"),
        ("ComputeNoStr", "compute", "NoStr: (its message could not be made", "0.1000"),
        ("MadeScenarioError", "compute", "ScenarioError: made in a factory", "0.1000"),
    ],
)  # fmt: skip
def test_a_users_code_raising_anything_in_a_run_is_a_failed_run_with_the_results_kept(
    name, method, raised, t, tmp_path, monkeypatch, capsys
):
    """The package's own error classes included, when the user's code raised them (not bad
    input: exit 1, not 2), and an exception whose __str__ raises (named by its type): one line
    naming the controller, the time and the exception; pid's finished run and the partial log
    kept."""
    module = f"userrun_{name.lower()}"
    code, line = _run_users(tmp_path, monkeypatch, capsys, module, f"{module}:{name},pid")
    assert code == 1, line
    assert f"{module}:{name}: controller 'late' on 'joint_module' failed at t = {t} s" in line
    assert f"its {method} raised {raised}" in line and f"{module}.py:" in line, line
    out = tmp_path / "out"
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["controllers"]["pid"]["completed"] and doc["controllers"]["pid"]["steps"] == 200
    mine = doc["controllers"][f"{module}:{name}"]
    assert mine["completed"] is False and mine["steps"] == round(float(t) * 1000)
    assert (out / "logs" / "pid.csv").exists() and (out / "INCOMPLETE").exists()


def test_a_users_init_raising_an_exception_whose_str_raises_is_bad_input(
    tmp_path, monkeypatch, capsys
):
    code, line = _run_users(tmp_path, monkeypatch, capsys, "userrun_init", "userrun_init:InitNoStr")
    assert code == 2, line
    assert "controller 'userrun_init:InitNoStr': InitNoStr(context, gains) raised NoStr" in line
    assert "(its message could not be made" in line and "userrun_init.py, line" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mods"]  # nothing written


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("SizesRaise", "its diagnostic_sizes(task) raised ValueError: no sizes ("),
        ("SizesNegative", "its diagnostic_sizes(task) gives 'x' = -1; a diagnostic's size is"),
        ("SizesBool", "its diagnostic_sizes(task) gives 'x' = True; a diagnostic's size is"),
        ("SizesList", "its diagnostic_sizes(task) returned [('x', 1)]; it returns a dict"),
        ("UnitsNumber", "its diagnostic_units(task) gives 'x' = 5; a diagnostic's unit is"),
        ("UnitsUndeclared", "its diagnostic_units(task) names 'y', which its "
         "diagnostic_sizes(task) does not declare (declared: 'x')"),
        ("UnitsTooMany", "gives 'x' = ['m', 'm']; a diagnostic's unit is a string, or a list "
         "of 1 strings"),
    ],
)  # fmt: skip
def test_diagnostic_sizes_and_units_are_checked_at_build_naming_the_controller(
    name, expected, tmp_path, monkeypatch, capsys
):
    module = f"userdiag_{name.lower()}"
    code, line = _run_users(tmp_path, monkeypatch, capsys, module, f"pid,{module}:{name}")
    assert code == 2, line
    assert f"controller '{module}:{name}': " in line and expected in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mods"]  # before any output


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("ReturnsText", "its diagnostics returned 'nope', not a dict"),
        ("ReturnsUndeclared", "its diagnostics returned 'y', which its diagnostic_sizes does "
         "not declare"),
        ("ReturnsTooLong", "its diagnostics returned 'x' = array([0., 0., 0., 0., 0.]), not 1 "
         "real number"),
        ("ReturnsText2", "its diagnostics returned 'x' = array(['a'], dtype='<U1'), not 1 real"),
    ],
)  # fmt: skip
def test_diagnostics_returning_what_cannot_be_logged_is_a_failed_run_saying_what_was_expected(
    name, expected, tmp_path, monkeypatch, capsys
):
    module = f"userdiagrun_{name.lower()}"
    code, line = _run_users(tmp_path, monkeypatch, capsys, module, f"{module}:{name},pid")
    assert code == 1, line
    assert "controller 'declares' on 'joint_module' failed at t = 0.1000 s (step 100)" in line
    assert expected in line and "(declared: 'x' (1))" in line, line
    doc = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert doc["controllers"]["pid"]["completed"]
    assert doc["controllers"][f"{module}:{name}"]["steps"] == 100


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("PathDefault", "its gain table is a PosixPath (PosixPath('/tmp/table.csv'))"),
        ("EnumDefault", "its gain mode is a Mode (<Mode.FAST: 'fast'>)"),
        ("CallableDefault", "its gain schedule is a builtin_function_or_method (<built-in"),
    ],
)  # fmt: skip
def test_a_users_gain_json_cannot_hold_is_refused_at_build_naming_it(
    name, expected, tmp_path, monkeypatch, capsys
):
    """metrics.json records the gains each run ran with: refused before any run (it was
    written after them, and failed: exit 1, no metrics.json)."""
    module = f"usergain_{name.lower()}"
    code, line = _run_users(tmp_path, monkeypatch, capsys, module, f"pid,{module}:{name}")
    assert code == 2, line
    assert f"controller '{module}:{name}': {expected}" in line, line
    assert "a run records the gains it ran with as JSON" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mods"]
