"""A user's arm from its URDF: a gripper's fingers frozen by default (and on request), the
module catalogue a ``modules_file`` extends, COLLADA-only meshes, and the set-up a run states."""

import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from cobot_uk.actuators.params import DEFAULT_MODULES_FILE, load_modules, module_library
from cobot_uk.cli.run_arm import main
from cobot_uk.errors import ModelError, ScenarioError, UnknownNameError
from cobot_uk.robots import urdf as urdf_tools
from cobot_uk.robots.arms import robots_dir
from cobot_uk.robots.custom import urdf_robot
from cobot_uk.scenario import build_simulation, scenario_from_mapping
from cobot_uk.scenario.build import resolve_robot, with_fixed_joints
from cobot_uk.scenario.setup import QUATERNION_ORDER, frame_pose, run_setup
from cobot_uk.simulation.plant import build_mujoco

ROOT = Path(__file__).resolve().parents[1]
PANDA_URL = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"
PANDA_PATH = robots_dir() / "panda_description/urdf/panda.urdf"
XARM_URL = "package://example-robot-data/robots/xarm_description/urdf/xarm7.urdf"
KINOVA_URL = "package://example-robot-data/robots/kinova_description/robots/kinova.urdf"
ARM = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGERS = ("panda_finger_joint1", "panda_finger_joint2")


def _scenario(robot, task=None):
    return scenario_from_mapping({"robot": robot, "task": task or {"amplitude_deg": 5.0}})


# ---------------------------------------------------------------- a gripper's fingers


def test_the_panda_urdf_has_prismatic_finger_joints_with_an_effort_limit():
    """The premise: without the rule both fingers would get a 100 N joint module."""
    joints = {j.get("name"): j for j in ET.parse(PANDA_PATH).getroot().findall("joint")}
    for name in FINGERS:
        assert joints[name].get("type") == "prismatic"
        assert float(joints[name].find("limit").get("effort")) == 100.0
    assert set(FINGERS) <= set(urdf_tools.movable_joints(PANDA_PATH.read_text()))


def test_a_grippers_fingers_are_frozen_by_default_with_a_note():
    robot = urdf_robot(PANDA_URL)
    assert robot.joint_names == ARM and robot.n == 7
    assert robot.fixed_joints == FINGERS
    assert not set(FINGERS) & set(urdf_tools.movable_joints(robot.urdf))  # fixed in the URDF
    (note,) = robot.notes
    assert all(f in note for f in FINGERS)
    assert "robot.fixed_joints = []" in note and "--fixed-joints none" in note
    # the arm's own joints keep their automatic modules: none is sized for a finger's 100 N
    assert [m.name for m in robot.modules] == ["large"] * 4 + ["small"] * 3
    assert robot.flange_link == "panda_link7"


@pytest.mark.parametrize(
    ("name", "kind", "frozen"),
    [
        ("panda_finger_joint1", "prismatic", True),
        ("left_GRIPPER_slide", "prismatic", True),
        ("jaw_a", "prismatic", True),
        ("claw", "prismatic", True),
        ("finger_joint", "revolute", False),  # a hand's revolute finger is a joint of the robot
        ("slider", "prismatic", False),  # a linear axis, not a gripper
    ],
)
def test_the_finger_rule(name, kind, frozen):
    urdf = (
        '<robot name="r"><link name="a"/><link name="b"/>'
        f'<joint name="{name}" type="{kind}"><parent link="a"/><child link="b"/>'
        '<limit lower="0" upper="0.04" effort="10" velocity="1"/></joint></robot>'
    )
    assert urdf_tools.finger_joints(urdf) == ([name] if frozen else [])


def test_fixed_joints_empty_drives_the_fingers_too():
    robot = urdf_robot(PANDA_URL, fixed_joints=[])
    assert robot.joint_names == ARM + FINGERS
    assert robot.fixed_joints == ()
    (note,) = robot.notes  # what a rotary module on a sliding joint means
    assert note.startswith("panda_finger_joint1, panda_finger_joint2: prismatic, each driven by a "
                           "rotary joint module as if its metres were radians")  # fmt: skip
    assert "task.amplitude_deg" in note and "--fixed-joints" in note


def test_fixed_joints_named_freeze_those_and_only_those():
    robot = urdf_robot(PANDA_URL, fixed_joints=["panda_joint7", "panda_finger_joint2"])
    assert robot.joint_names == (*ARM[:-1], "panda_finger_joint1")
    assert robot.fixed_joints == ("panda_joint7", "panda_finger_joint2")
    (note,) = robot.notes  # the frozen joints named by the user: nothing to explain of them
    assert note.startswith("panda_finger_joint1: prismatic, each driven by a rotary joint module")


def test_the_joints_listed_are_driven_and_the_others_frozen():
    robot = urdf_robot(PANDA_URL, joints=[*ARM, "panda_finger_joint1"])
    assert robot.joint_names == (*ARM, "panda_finger_joint1")
    assert robot.fixed_joints == ("panda_finger_joint2",)
    frozen, sliding = robot.notes
    assert frozen.startswith("panda_finger_joint2: not in robot.joints, frozen at zero")
    assert sliding.startswith("panda_finger_joint1: prismatic, each driven by a rotary")


def test_an_arm_without_a_driven_prismatic_joint_has_no_sliding_note():
    assert not any("prismatic, each driven" in n for n in urdf_robot(XARM_URL).notes)
    assert not any("prismatic, each driven" in n for n in urdf_robot(PANDA_URL).notes)


@pytest.mark.parametrize(
    ("options", "error", "message"),
    [
        ({"fixed_joints": ["panda_joint9"]}, UnknownNameError,
         r"unknown robot\.fixed_joints \(--fixed-joints\) joint 'panda_joint9'; available: "
         r"panda_finger_joint1, .*panda_joint7$"),
        ({"joints": list(ARM), "fixed_joints": ["panda_joint7"]}, ScenarioError,
         r"robot\.joints and robot\.fixed_joints both name \['panda_joint7'\]"),
    ],
    ids=["unknown", "both"],
)  # fmt: skip
def test_fixed_joint_errors(options, error, message):
    with pytest.raises(error, match=message):
        urdf_robot(PANDA_URL, **options)


def test_the_scenario_key_and_the_flag_reach_the_arm():
    default = resolve_robot(_scenario({"urdf": PANDA_URL}))
    assert default.fixed_joints == FINGERS
    driven = resolve_robot(_scenario({"urdf": PANDA_URL, "fixed_joints": []}))
    assert driven.joint_names == ARM + FINGERS
    flagged = with_fixed_joints(_scenario({"urdf": PANDA_URL}), ("panda_joint7",))
    assert flagged.robot.fixed_joints == ("panda_joint7",)
    assert resolve_robot(flagged).joint_names == (*ARM[:-1], *FINGERS)
    with pytest.raises(ScenarioError, match=r"--fixed-joints goes with a URDF arm .*'panda'"):
        with_fixed_joints(_scenario({"name": "panda"}), ())
    with pytest.raises(Exception, match=r"robot\.fixed_joints goes with robot\.urdf"):
        _scenario({"name": "panda", "fixed_joints": []})


def test_the_panda_urdf_runs_a_sine_with_its_fingers_frozen():
    """The sine about home moves every joint by 5 deg: a finger driven (home 0.02 m of a
    0.04 m stroke) would be refused as beyond its limits; frozen, the arm runs."""
    sim = build_simulation(_scenario({"urdf": PANDA_URL}), "pid")
    assert sim.joint_names == ARM and sim.plant.model.nv == 7
    r = sim.run(0.05)
    assert r.completed and np.all(np.isfinite(r.q))


# ---------------------------------------------------------------- modules of one's own


def _module_file(tmp_path, name: str, edits: dict[str, str]):
    """A modules file of one module, the shipped reference module's table named ``name`` with
    ``edits`` (text replacements) applied."""
    text = DEFAULT_MODULES_FILE.read_text()
    block = text[text.index("[modules.tbm6025_csf17]") : text.index("[modules.large]")]
    for old, new in edits.items():
        assert old in block
        block = block.replace(old, new)
    path = tmp_path / "my_modules.toml"
    path.write_text(block.replace("tbm6025_csf17", name))
    return path


def test_auto_chooses_among_the_shipped_and_the_users_modules(tmp_path):
    # wrist22: the reference module held to 21.8 N m, the smallest that delivers the xArm7's
    # 20 N m wrist joints (shipped: small, 28 N m); joints 1-5 need a shipped module
    edits = {"i_max = 8.5": "i_max = 3.5", "peak_torque = 54.0": "peak_torque = 22.0"}
    path = _module_file(tmp_path, "wrist22", edits)
    assert load_modules(path)["wrist22"].torque_limit == pytest.approx(21.84)
    robot = urdf_robot(XARM_URL, modules_file=path)
    assert [m.name for m in robot.modules] == ["tbm6025_csf17"] * 5 + ["wrist22"] * 2
    assert robot.notes == ()
    # a module named in full comes from either catalogue too
    named = urdf_robot(XARM_URL, modules_file=path, modules=["large"] * 5 + ["wrist22"] * 2)
    assert [m.name for m in named.modules] == ["large"] * 5 + ["wrist22"] * 2


def test_a_users_module_of_a_shipped_name_replaces_it_with_a_note(tmp_path):
    path = _module_file(tmp_path, "small", {"ratio = 100.0": "ratio = 120.0"})
    library, notes = module_library(path)
    assert library["small"].reducer.ratio == 120.0 and set(library) == set(load_modules())
    assert notes == (f"joint module 'small' of {path} replaces the shipped module of that name",)
    robot = urdf_robot(XARM_URL, modules_file=path, modules="small", torque_limit_from_urdf=False)
    assert {m.reducer.ratio for m in robot.modules} == {120.0}
    assert robot.notes == notes
    assert module_library(DEFAULT_MODULES_FILE) == (load_modules(), ())  # no self-replacement


def test_a_registered_arms_modules_file_extends_the_shipped_modules(tmp_path):
    path = _module_file(tmp_path, "spare", {})
    sim = build_simulation(
        _scenario({"name": "panda", "options": {"modules_file": str(path)}}), "pid"
    )
    assert [m.name for m in sim.actuator.modules] == ["large"] * 4 + ["small"] * 3


# ---------------------------------------------------------------- COLLADA-only meshes


def test_a_collada_only_arm_is_refused_saying_how_to_convert():
    robot = urdf_robot(KINOVA_URL)
    first = urdf_tools.collision_meshes(robot.urdf)[0]
    assert first.endswith("kinova_description/meshes/base.dae")  # the premise
    with pytest.raises(ModelError) as info:
        build_mujoco(robot.urdf, robot.joint_names, [0.1] * robot.n, [0.0] * robot.n, 1e-3)
    message = str(info.value)
    assert message.startswith(f"MuJoCo cannot read the COLLADA collision mesh {first} ")
    for hint in ("STL or OBJ", "assimp export in.dae out.stl", "trimesh", "robot.package_dirs"):
        assert hint in message
    with pytest.raises(ModelError, match=re.escape(first)):
        build_simulation(_scenario({"urdf": KINOVA_URL}), "pid")


def test_stl_collision_meshes_pass_the_check():
    urdf = urdf_robot(PANDA_URL).urdf
    assert urdf_tools.collision_meshes(urdf) and all(
        f.endswith(".stl") for f in urdf_tools.collision_meshes(urdf)
    )
    urdf_tools.check_mujoco_meshes(urdf)  # raises nothing


# ---------------------------------------------------------------- the run's set-up


def test_the_setup_names_each_joints_module_and_limits():
    sc = _scenario({"urdf": PANDA_URL})
    robot = resolve_robot(sc)
    setup = run_setup(robot, build_simulation(sc, "pid", robot=robot))
    assert [j.joint for j in setup.joints] == list(ARM)
    for j, module in zip(setup.joints, robot.modules, strict=True):
        assert j.module == module.name
        assert j.torque_limit_Nm == pytest.approx(module.torque_limit)
        assert j.current_limit_A == pytest.approx(module.motor.i_max)
    assert setup.joints[0].torque_limit_Nm == pytest.approx(87.0)  # the URDF's effort limit
    lines = setup.lines()
    assert any(re.fullmatch(r"  panda_joint1 -> large \(87 N m, 6\.971 A\)", x) for x in lines)
    assert "  frozen at zero, no module: panda_finger_joint1, panda_finger_joint2" in lines
    assert lines[-1] == f"note: {robot.notes[0]}"
    doc = setup.document()
    assert doc["fixed_joints"] == list(FINGERS) and doc["notes"] == list(robot.notes)
    amps = 12.0 / robot.modules[4].joint_torque_constant
    wrist = {"joint": "panda_joint5", "module": "small", "torque_limit_Nm": 12.0,
             "current_limit_A": pytest.approx(amps)}  # fmt: skip
    assert doc["joints"][4] == wrist


def test_the_setup_states_the_tracked_frame_and_its_start_pose():
    import pinocchio as pin

    # the task tracks panda_link7 (robot.frame), not the flange that carries the payload
    task = {"kind": "circle", "size_m": 0.05, "period_s": 2.0}
    sc = _scenario({"name": "panda", "frame": "panda_link7"}, task)
    robot = resolve_robot(sc)
    assert robot.flange_link == "panda_hand_tcp"  # the premise
    sim = build_simulation(sc, "uk-arc", robot=robot)
    setup = run_setup(robot, sim)
    f = setup.frame
    assert f.name == "panda_link7" and f.tracked
    # the pose at the run's start posture, from Pinocchio directly
    model = pin.buildModelFromXML(robot.urdf)
    data = model.createData()
    q = pin.neutral(model)
    for name, qi in zip(robot.joint_names, sim.q0, strict=True):
        q[model.joints[model.getJointId(name)].idx_q] = qi
    pin.framesForwardKinematics(model, data, q)
    pose = data.oMf[model.getFrameId("panda_link7")]
    np.testing.assert_allclose(f.position_m, pose.translation, atol=1e-12)
    w, x, y, z = f.quaternion_wxyz
    assert w >= 0 and abs(np.linalg.norm(f.quaternion_wxyz) - 1) < 1e-12
    R = pin.Quaternion(w, x, y, z).toRotationMatrix()  # Pinocchio's constructor takes w first
    np.testing.assert_allclose(R, pose.rotation, atol=1e-12)
    np.testing.assert_allclose(pin.rpy.rpyToMatrix(np.deg2rad(f.rpy_deg)), pose.rotation,
                               atol=1e-12)  # fmt: skip
    line = next(x for x in setup.lines() if "frame" in x)
    assert line.startswith("  tracked frame 'panda_link7' at the start: position (")
    assert f"quaternion ({QUATERNION_ORDER})" in line and "roll-pitch-yaw (" in line
    assert setup.document()["frame"]["quaternion_order"] == "w, x, y, z"


def test_the_setup_states_a_constraints_own_frame_not_the_end_effectors(monkeypatch):
    """A constraint of one's own on another frame (the elbow's panda_link4): that frame is the
    one stated as tracked, with its pose, not the arm's end-effector frame."""
    monkeypatch.syspath_prepend(str(ROOT / "examples"))
    from custom_constraint import HeightSine

    sc = _scenario({"name": "panda"}, {"kind": "custom", "constraint": "custom_constraint:height"})
    robot = resolve_robot(sc)
    row = HeightSine("panda_link4", robot.n, 0.3, amplitude=0.01)
    sim = build_simulation(sc, "uk-arc", robot=robot, task=row)
    setup = run_setup(robot, sim)
    assert robot.ee_frame != "panda_link4"  # the premise
    assert setup.frame.name == "panda_link4" and setup.frame.tracked
    elbow = frame_pose(robot, "panda_link4", sim.q0)
    assert setup.frame.position_m == elbow.position_m
    assert "  tracked frame 'panda_link4' at the start" in "\n".join(setup.lines())


def test_a_joint_tasks_setup_gives_the_end_effector_frame_untracked():
    sc = _scenario({"name": "panda"})
    robot = resolve_robot(sc)
    setup = run_setup(robot, build_simulation(sc, "pid", robot=robot))
    assert setup.frame.name == robot.ee_frame and not setup.frame.tracked
    assert "end-effector frame (the task tracks joints) 'panda_hand_tcp'" in "\n".join(
        setup.lines()
    )


# ---------------------------------------------------------------- the command line


def test_fingers_driven_from_the_command_line_leave_their_stroke_under_the_default_sine(capsys):
    """Driven, the fingers' sine about home leaves their 4 cm stroke: refused, naming them."""
    code = main(["--robot", PANDA_URL, "--fixed-joints", "none", "--duration", "0.05"])
    assert code == 2
    err = capsys.readouterr().err
    assert "panda_finger_joint1=" in err and "outside the joint limits" in err


def test_the_run_prints_its_setup_once_and_keeps_it(tmp_path, capsys):
    out = tmp_path / "out"
    frozen = "panda_joint7,panda_finger_joint1,panda_finger_joint2"
    args = ["--robot", PANDA_URL, "--fixed-joints", frozen, "--controller", "pid,ctc",
            "--duration", "0.05", "--no-plots", "--no-animation", "--out", str(out)]  # fmt: skip
    code = main(args)
    assert code == 0
    stdout = capsys.readouterr().out
    lines = stdout.splitlines()
    head = "panda: 6 joint(s), module (torque limit, current limit)"
    assert lines.count(head) == 1 and stdout.index(head) < stdout.index("rms err [deg]")
    assert "  panda_joint1 -> large (87 N m, 6.971 A)" in lines
    assert "panda_joint7 ->" not in stdout
    assert f"  frozen at zero, no module: {frozen.replace(',', ', ')}" in lines
    assert "end-effector frame (the task tracks joints) 'panda_link6' at the start" in stdout
    assert "note:" not in stdout  # every frozen joint was named
    doc = json.loads((out / "metrics.json").read_text())
    assert [j["joint"] for j in doc["setup"]["joints"]] == list(ARM[:-1])
    assert doc["setup"]["fixed_joints"] == frozen.split(",")
    assert doc["setup"]["frame"]["name"] == "panda_link6"
    assert json.loads((out / "scenario.json").read_text())["robot"]["fixed_joints"] == list(
        frozen.split(",")
    )


def test_fixed_joints_flag_with_an_empty_name_is_refused_by_the_parser(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--robot", PANDA_URL, "--fixed-joints", "panda_joint1,"])
    assert info.value.code == 2
    assert "--fixed-joints takes joint names J1,J2,... or none, got 'panda_joint1,'" in (
        capsys.readouterr().err
    )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--robot", "panda", "--fixed-joints", "panda_joint7"],
         "--fixed-joints goes with a URDF arm (--robot PATH.urdf, or robot.urdf in the scenario)"),
        (["--robot", PANDA_URL, "--fixed-joints", "elbow"],
         "unknown robot.fixed_joints (--fixed-joints) joint 'elbow'; available: "),
    ],
    ids=["registered-robot", "unknown-joint"],
)  # fmt: skip
def test_fixed_joints_flag_errors_exit_2_before_any_output(args, message, tmp_path, capsys):
    assert main([*args, "--duration", "0.05", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("error:") == 1
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("out", "message"),
    [("full", "the folder is not empty; choose another, or add --overwrite"),
     ("", "--out: the folder name is empty"),
     ("a_file", "exists and is not a folder")],
    ids=["not-empty", "empty-name", "a-file"],
)  # fmt: skip
def test_a_bad_out_is_refused_before_the_setup_is_printed(out, message, tmp_path, monkeypatch,
                                                          capsys):  # fmt: skip
    """--out is checked before the arm is built and its set-up printed: nothing on stdout."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "old.txt").write_text("kept")
    (tmp_path / "a_file").write_text("kept")
    args = ["--robot", PANDA_URL, "--controller", "pid", "--duration", "0.05", "--out", out]
    assert main(args) == 2
    captured = capsys.readouterr()
    assert captured.out == ""  # no set-up, no report: the error comes first
    assert message in captured.err and captured.err.count("error:") == 1
    assert (tmp_path / "full" / "old.txt").read_text() == "kept"
