"""Bad input, table-driven: every bad flag, scenario file, module data and --out folder exits 2
with one error line naming the field (and the file it came from), before anything is written.

Each case runs ``run_arm.main`` in a folder of its own (the current folder too), with
``--out <case>/out``; afterwards nothing may have been created there: no output folder, no
``.out.tmp-*`` temporary folder, no ``.out.lock``, no ``runs/``. The library API's own cases
(``scenario_from_mapping``, ``build_simulation``) raise the package's errors naming the field.
"""

from __future__ import annotations

import os
import re
import tomllib
from dataclasses import fields
from pathlib import Path

import pytest

from cobot_uk.cli.run_arm import main
from cobot_uk.errors import CobotUKError, InvalidParameterError
from cobot_uk.scenario import Scenario, build_simulation, scenario_from_mapping

ROOT = Path(__file__).resolve().parents[1]
TCP = ROOT / "scenarios" / "recorded" / "panda_tcp.csv"  # a shipped end-effector path
IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0

# the shortest runs: one fast controller, no plots, no animation, 0.2 s (if a case were wrongly
# accepted it would start a run: that run stays short)
FAST = ["--controller", "pid", "--no-plots", "--no-animation"]
JM = ["--robot", "joint_module", *FAST, "--duration", "0.2"]
GOOD_FILE = '[robot]\nname = "joint_module"\n\n[task]\nkind = "sine"\nduration_s = 0.2\n'
PANDA_FILE = '[robot]\nname = "panda"\n\n[task]\nkind = "sine"\nduration_s = 0.2\n'


def tree(root: Path) -> set[str]:
    """Every path under ``root`` (hidden ones included), relative to it."""
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def run_main(argv: list[str]) -> int:
    """``main(argv)``'s exit status; argparse's errors (SystemExit) included."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def assert_one_error(err: str, expected: tuple[str, ...]) -> str:
    """stderr holds exactly one line starting with 'error:', no traceback, and that line
    contains every ``expected`` substring; returns that line."""
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(lines) == 1, err
    for part in expected:
        assert part in lines[0], (part, lines[0])
    return lines[0]


class Case:
    """One row of the table: ``argv`` (``{dir}`` and ``{scenario}`` are replaced by the case's
    folder and the scenario file's path), the scenario file's content (text, bytes, or None: no
    file), the substrings expected in the error line (``{scenario}``, ``{dir}`` replaced too)."""

    def __init__(self, id, argv, expected, scenario=None, *, marks=(), setup=None):
        self.id, self.argv, self.expected, self.scenario = id, argv, expected, scenario
        self.marks, self.setup = marks, setup

    def param(self):
        return pytest.param(self, id=self.id, marks=self.marks)


def _file(*extra):
    """argv of a scenario file case: --scenario FILE plus ``extra`` flags."""
    return ["--scenario", "{scenario}", *FAST, *extra]


def _unreadable(case_dir: Path) -> None:
    (case_dir / "s.toml").chmod(0)


def _readonly_parent(case_dir: Path) -> None:
    (case_dir / "ro").mkdir()
    (case_dir / "ro").chmod(0o500)


def _bad_modules_files(case_dir: Path) -> None:
    (case_dir / "missing_table.toml").write_text('[modules.small]\ndescription = "no tables"\n')
    (case_dir / "latin1.toml").write_bytes(
        '[modules.x]\ndescription = "caf\xe9"\n'.encode("latin-1")
    )
    shipped = (ROOT / "models" / "joint_modules.toml").read_text()
    negative = re.sub(r"(?m)^R = ", "R = -", shipped, count=1)  # the first module's resistance
    assert negative != shipped
    (case_dir / "negative.toml").write_text(negative)
    (case_dir / "unknown_key.toml").write_text("[modules.x]\nmotr = {R = 1.0}\n")
    (case_dir / "a_folder.toml").mkdir()


# a user's modules that fail where they are imported or built, one per case (a module once
# imported stays imported); written beside the case's folder, on the Python path
USER_MODULES = {
    "bad_syntax": "x = 1\ndef f(:\n    pass\n",
    "bad_raises": "VALUE = 1\nraise RuntimeError('no licence server')\n",
    "bad_scenario_raises": "raise RuntimeError('no licence server')\n",
    "bad_imports": "import os\nimport bad_not_installed_anywhere\n",
    "bad_controllers": (
        "from dataclasses import dataclass\n"
        "from cobot_uk.controllers import Controller, Gains\n"
        "@dataclass(frozen=True)\n"
        "class G(Gains):\n"
        "    kp: float = 1.0\n"
        "    def __post_init__(self):\n"
        "        if self.kp < 0:\n"
        "            raise ValueError('kp < 0')\n"
        "class Abstract(Controller):\n"
        "    name, Gains = 'abstract', G\n"
        "class Fails(Abstract):\n"
        "    def __init__(self, context, gains=None):\n"
        "        raise ValueError('no torque table')\n"
        "    def compute(self, state, t, task):\n"
        "        return state.G\n"
    ),
    "bad_gains": (
        "from dataclasses import dataclass\n"
        "from cobot_uk.controllers import Controller, Gains\n"
        "@dataclass(frozen=True)\n"
        "class G(Gains):\n"
        "    kp: float = 1.0\n"
        "    kd: float | tuple[float, ...] = 0.1\n"
        "    mode: str = 'plain'\n"
        "@dataclass(frozen=True)\n"
        "class NanG(Gains):\n"
        "    kp: float = float('nan')\n"
        "class PD(Controller):\n"
        "    name, Gains = 'bad-gains-pd', G\n"
        "    def compute(self, state, t, task):\n"
        "        return state.G\n"
        "class NanDefault(PD):\n"
        "    Gains = NanG\n"
    ),
    "bad_constraints": (
        "from cobot_uk.constraints.base import Constraint\n"
        "class EvaluateFails(Constraint):\n"
        "    def __init__(self, robot):\n"
        "        self.m, self.n = 1, robot.n\n"
        "    def evaluate(self, state, t):\n"
        "        return 1 / 0\n"
        "def factory_fails(robot):\n"
        "    raise ValueError('no such tool')\n"
        "def returns_none(robot):\n"
        "    pass\n"
    ),
}


def _user_modules(case_dir: Path) -> Path:
    folder = case_dir.parent / "modules"
    folder.mkdir(exist_ok=True)
    for name, text in USER_MODULES.items():
        (folder / f"{name}.py").write_text(text)
    return folder


def _reference_files(case_dir: Path) -> None:
    """Bad recorded references of every kind (issue 19, items 5 to 7), beside good ones."""
    import numpy as np

    from cobot_uk.robots import load_robot

    panda = load_robot("panda")
    t = np.arange(40) * 0.01  # 100 Hz
    q = panda.home + 0.05 * np.sin(np.outer(t, np.arange(1, 8)))
    cols = {"time": t, **{j: q[:, k] for k, j in enumerate(panda.joint_names)}}
    text = (
        ",".join(cols)
        + "\n"
        + "".join(",".join(f"{c[k]:.6f}" for c in cols.values()) + "\n" for k in range(len(t)))
    )
    (case_dir / "good.csv").write_text(text)
    np.savez(case_dir / "two_lengths.npz", **{**cols, "panda_joint3": q[:-1, 2]})
    np.save(case_dir / "renamed.npy", q)
    (case_dir / "renamed.npy").rename(case_dir / "renamed.npz")
    np.savez(case_dir / "good.npz", **cols)
    (case_dir / "truncated.npz").write_bytes((case_dir / "good.npz").read_bytes()[:900])
    np.savez(case_dir / "pickle.npz", **{**cols, "panda_joint1": np.array([{}] * 40, object)})
    (case_dir / "zero.npz").write_bytes(b"")
    import zipfile

    with zipfile.ZipFile(case_dir / "not_npy.npz", "w") as archive:  # members not .npy arrays
        archive.writestr("time.npy", b"x")
    with zipfile.ZipFile(case_dir / "text_member.npz", "w") as archive:
        archive.writestr("readme.txt", "hello")
    vel = ",".join(f"{j}_acc" for j in panda.joint_names)
    lines = text.splitlines()
    (case_dir / "acc_only.csv").write_text(  # accelerations without the velocities
        "\n".join([lines[0] + "," + vel] + [r + ",0" * 7 for r in lines[1:]]) + "\n"
    )
    (case_dir / "latin1.csv").write_bytes(text.replace("panda_joint7", "gelenk_\xfc7").encode(
        "latin-1"))  # fmt: skip
    row = ",".join(["1"] * 200_007) + "\n"  # 200 000 columns more than the arm's
    header = ",".join([*cols, *(f"s{k}" for k in range(200_000))])
    (case_dir / "wide.csv").write_text(
        header + "\n" + "".join(f"{k / 100},{row}" for k in range(8))
    )
    (case_dir / "nan.csv").write_text(text.replace("\n0.100000,", "\nnan,", 1))
    (case_dir / "a_folder.csv").mkdir()


REFERENCE = ["--task", "file", *FAST, "--reference"]

# a user's two-link arm (the fuzz's), and copies of it with one element changed
ARM_URDF = """<?xml version="1.0"?>
<robot name="arm">
  <link name="base"><inertial><mass value="2"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l1"><inertial><mass value="1"/><origin xyz="0 0 0.15"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.002" ixy="0" ixz="0" iyz="0"/></inertial>COLLISION</link>
  <link name="l2"><inertial><mass value="0.5"/><origin xyz="0 0 0.1"/>
    <inertia ixx="0.005" iyy="0.005" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.05"/><axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="40" velocity="2"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="20" velocity="2.5"/></joint>
</robot>
"""
BAD_URDFS = {  # file stem: (the text replaced, by what)
    "mass_nan": ('<mass value="0.5"/>', '<mass value="nan"/>'),
    "mass_inf": ('<mass value="0.5"/>', '<mass value="inf"/>'),
    "mass_huge": ('<mass value="0.5"/>', '<mass value="1e30"/>'),
    "mass_negative": ('<mass value="0.5"/>', '<mass value="-1"/>'),
    "inertia_nan": ('ixx="0.005"', 'ixx="nan"'),
    "inertia_not_pd": ('ixx="0.005"', 'ixx="-0.005"'),
    "inertia_triangle": (
        'ixx="0.005" iyy="0.005" izz="0.001"',
        'ixx="0.001" iyy="0.001" izz="0.5"',
    ),
    "effort_text": ('effort="40"', 'effort="forty"'),
    "effort_zero": ('effort="40"', 'effort="0"'),
    "axis_zero": ('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>'),
    "origin_nan": ('<origin xyz="0 0 0.3"/>', '<origin xyz="0 nan 0.3"/>'),
    "two_links_l1": ('<link name="l2">', '<link name="l1">'),
    "spherical": ('name="j2" type="revolute"', 'name="j2" type="spherical"'),
    "orphan": ("</robot>", '<link name="orphan"/></robot>'),
    "truncated": ("</robot>", "</rob"),
    "ascii_stl": (
        "COLLISION",
        '<collision><geometry><mesh filename="ascii.stl"/></geometry></collision>',
    ),
}


def _urdfs(case_dir: Path) -> None:
    """The arm's URDF, its broken copies, a scenario folder-free mesh (an ASCII STL, which
    MuJoCo does not read)."""
    (case_dir / "arm.urdf").write_text(ARM_URDF.replace("COLLISION", ""))
    for stem, (old, new) in BAD_URDFS.items():
        text = ARM_URDF.replace(old, new)
        assert text != ARM_URDF, stem
        (case_dir / f"{stem}.urdf").write_text(text.replace("COLLISION", ""))
    (case_dir / "ascii.stl").write_text(
        "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
        "vertex 0 1 0\nendloop\nendfacet\nendsolid t\n"
    )


URDF_ARM = [*FAST, "--duration", "0.2", "--robot"]
URDF_REFUSALS = {  # file stem: what its error line names besides the file
    "mass_nan": ("link 'l2' <inertial> <mass", "finite"),
    "mass_inf": ("link 'l2' <inertial> <mass", "finite"),
    "mass_huge": ("link 'l2' <inertial> <mass", "[0, 10000]"),
    "mass_negative": ("link 'l2' <inertial> <mass", "[0, 10000]"),
    "inertia_nan": ("link 'l2' <inertial> <inertia ixx", "finite"),
    "inertia_not_pd": ("link 'l2' <inertial> <inertia>", "not positive semi-definite"),
    "inertia_triangle": ("link 'l2' <inertial> <inertia>", "triangle inequality", "no rigid body"),
    "effort_text": ("joint 'j1' <limit effort", "number"),
    "effort_zero": ("joint 'j1' <limit effort=\"0\">", "> 0"),
    "axis_zero": ("joint 'j1' <axis", "zero axis"),
    "origin_nan": ("joint 'j2' <origin xyz", "finite"),
    "two_links_l1": ("<link name='l1'>", "more than once"),
    "spherical": ("joint 'j2' type='spherical'", "revolute"),
    "orphan": ("2 trees", "'orphan'"),
    "truncated": ("not valid XML",),
    "ascii_stl": ("MuJoCo could not build the URDF", "ascii.stl"),
}


CUSTOM = ["--robot", "joint_module", "--task", "custom", "--no-plots", "--no-animation",
          "--duration", "0.2", "--controller", "uk-arc", "--constraint"]  # fmt: skip


def _modules_file_scenario(name: str) -> str:
    return (
        f'[robot]\nname = "panda"\noptions = {{modules_file = "{{dir}}/{name}"}}\n\n'
        '[task]\nkind = "sine"\nduration_s = 0.2\n'
    )


CASES = [
    # ---- the command line: accepted silently before --------------------------------------
    Case(
        "duplicated-controller",
        [*JM, "--controller", "pid,ctc,pid"],
        ("--controller", "pid", "more than once"),
    ),
    Case(
        "duplicated-controller-spaces",
        [*JM, "--controller", "ctc, ctc"],
        ("--controller", "ctc", "more than once"),
    ),
    Case("no-controller", [*JM, "--controller", " , "], ("--controller", "at least one")),
    Case(
        "amplitude-on-step", [*JM, "--task", "step", "--amplitude", "10"], ("--amplitude", "step")
    ),
    Case("period-on-step", [*JM, "--task", "step", "--period", "2"], ("--period", "step")),
    Case("period-on-p2p", [*JM, "--task", "p2p", "--period", "2"], ("--period", "p2p")),
    Case("period-two-dt", [*JM, "--period", "0.002"], ("period_s", "2 dt")),
    Case("period-below-two-dt", [*JM, "--period", "0.0015"], ("period_s", "2 dt")),
    Case("period-one-dt", [*JM, "--period", "0.001"], ("period_s", "2 dt")),
    Case(
        "payload-1e6-joint-module",
        [*JM, "--payload", "1e6"],
        ("payload_kg", "rated payload", "joint_module"),
    ),
    Case(
        "payload-1e6-panda",
        ["--robot", "panda", *FAST, "--duration", "0.2", "--payload", "1e6"],
        ("payload_kg", "rated payload", "panda"),
    ),
    Case(
        "payload-over-rating-panda",
        ["--robot", "panda", *FAST, "--duration", "0.2", "--payload", "3.5"],
        ("payload_kg", "rated payload"),
    ),
    Case("duration-1e5", [*JM, "--duration", "1e5"], ("100000 s", "GB", "duration")),
    Case("duration-below-dt", [*JM, "--duration", "0.0005"], ("duration_s", "control period")),
    Case(
        "duration-not-multiple-of-dt",
        [*JM, "--duration", "0.2005"],
        ("duration_s", "whole number of control periods"),
    ),
    # issue 19: an end-effector task's duration is checked before its inverse kinematics
    # allocates (52 GiB for 1e6 s), and no duration overflows the count of its steps
    Case(
        "duration-1e6-circle",
        ["--robot", "panda", "--task", "circle", *FAST, "--duration", "1e6"],
        ("panda_circle", "1e+06 s", "679.00 GB", "4.00 GB allowed"),
    ),
    Case(
        "duration-1e308",
        [*JM, "--duration", "1e308"],
        ("task.duration_s = 1e+308 s", "inf control periods", "at most 1e+13"),
    ),
    Case(
        "duration-1e308-circle",
        ["--robot", "panda", "--task", "circle", *FAST, "--duration", "1e308"],
        ("task.duration_s = 1e+308 s", "control periods", "at most 1e+13"),
    ),
    # a recorded task's duration, the file's span at --time-scale: its error names the file
    Case(
        "time-scale-beyond-any-log",
        [
            "--robot",
            "panda",
            "--task",
            "ee_file",
            "--reference",
            str(TCP),
            *FAST,
            "--time-scale",
            "1.7e10",
        ],
        (
            f"{TCP}: played at task.time_scale 1.7e+10 the recorded samples span",
            "control periods",
            "more than any run can log (at most 1e+13); give a smaller time scale",
        ),
    ),
    Case(
        "time-scale-beyond-the-log-limit",
        [
            "--robot",
            "panda",
            "--task",
            "ee_file",
            "--reference",
            str(TCP),
            *FAST,
            "--time-scale",
            "1e6",
        ],
        (
            f"a run of 7.5e+06 s (task.duration_s, with {TCP} played at task.time_scale 1e+06) "
            "at dt = 0.001 s needs a log of",
            "GB allowed",
        ),
    ),
    Case(  # the fields the user sets, not the Simulation's own max_log_bytes
        "duration-beyond-the-log-limit",
        ["--robot", "panda", "--task", "circle", *FAST, "--duration", "1e6"],
        (
            "a run of 1e+06 s at dt = 0.001 s needs a log of",
            "GB allowed; shorten the run (task.duration_s, --duration) or raise "
            "simulation.max_log_gb",
        ),
    ),
    # issue 19: a key given for a task kind it does not apply to
    Case(
        "plane-on-a-step-task",
        [
            "--robot",
            "panda",
            "--task",
            "step",
            *FAST,
            "--duration",
            "0.2",
            "--set",
            "task.plane=../../etc/passwd",
        ],
        (
            "--set task.plane",
            "task.plane applies to the task kind(s) circle, line, eight, plane, "
            "pose, not to 'step'",
        ),
    ),
    Case(
        "amplitude-key-on-a-step-file",
        ["--scenario", "{scenario}", *FAST],
        ("{scenario}", "task.amplitude_deg applies to the task kind(s) sine, not to 'step'"),
        '[robot]\nname = "joint_module"\n[task]\nkind = "step"\nduration_s = 0.2\n'
        "amplitude_deg = 10\n",
    ),
    # issue 19: a nominal payload no joint module holds (the rating raised to study overloads)
    Case(
        "nominal-payload-1e308",
        [*JM, "--set", "robot.rated_payload_kg=1e308", "--set", "nominal.payload_kg=1e308"],
        (
            "--set nominal.payload_kg",
            "nominal.payload_kg = 1e+308 kg",
            "beyond its torque limit",
            "cannot hold",
            "nominal.payload_kg may be at most",
            "(0 to ",
        ),
    ),
    Case(
        "plant-payload-1e308",
        [*JM, "--set", "robot.rated_payload_kg=1e308", "--payload", "1e308"],
        ("plant.payload_kg = 1e+308 kg", "plant.payload_kg may be at most"),
    ),
    Case("size-on-joint-task", [*JM, "--size", "0.1"], ("--size", "end-effector")),
    Case("speed-on-joint-task", [*JM, "--speed", "0.1"], ("--speed", "end-effector")),
    Case("modules-without-urdf", [*JM, "--modules", "large"], ("--modules", "--robot")),
    Case(
        "missing-urdf",
        ["--robot", "{dir}/nowhere.urdf", *FAST, "--duration", "0.2"],
        ("--robot", "nowhere.urdf"),
    ),
    Case("unknown-controller", [*JM, "--controller", "pid,pdi"], ("controller", "'pdi'")),
    # ---- --out: an OS error was exit 1 with a traceback, an empty name accepted -----------
    Case("out-empty", [*JM, "--out", ""], ("--out",)),
    Case("out-blank", [*JM, "--out", "   "], ("--out", "empty")),
    Case(
        "out-current-folder-overwrite",
        [*JM, "--out", ".", "--overwrite"],
        ("--out", "current folder"),
    ),
    Case(
        "out-is-a-file",
        [*JM, "--out", "{dir}/afile"],
        ("--out", "afile", "not a folder"),
        setup=lambda d: (d / "afile").write_text("keep me\n"),
    ),
    Case(
        "out-below-a-file",
        [*JM, "--out", "{dir}/afile/out"],
        ("--out", "afile", "is a file"),
        setup=lambda d: (d / "afile").write_text("keep me\n"),
    ),
    Case(
        "out-deep-below-a-file",
        [*JM, "--out", "{dir}/afile/a/b/out"],
        ("--out", "afile", "is a file"),
        setup=lambda d: (d / "afile").write_text("keep me\n"),
    ),
    Case("out-device", [*JM, "--out", os.devnull], ("--out", os.devnull, "not a folder")),
    Case(
        "out-not-empty",
        [*JM, "--out", "{dir}/used"],
        ("--out", "used", "not empty"),
        setup=lambda d: ((d / "used").mkdir(), (d / "used" / "old.csv").write_text("1\n")),
    ),
    Case(
        "out-readonly-parent",
        [*JM, "--out", "{dir}/ro/out"],
        ("--out", "ro", "permission"),
        setup=_readonly_parent,
        marks=pytest.mark.skipif(IS_ROOT, reason="root writes into read-only folders"),
    ),
    Case(
        "out-proc-self",
        [*JM, "--out", "/proc/self/out"],
        ("--out", "/proc/self"),
        marks=pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="no /proc"),
    ),
    Case(
        "out-proc",
        [*JM, "--out", "/proc/cobot_uk_out"],
        ("--out", "/proc"),
        marks=[
            pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="no /proc"),
        ],
    ),
    Case(
        "out-sys",
        [*JM, "--out", "/sys/cobot_uk_out"],
        ("--out", "/sys"),
        marks=[
            pytest.mark.skipif(not Path("/sys/kernel").is_dir(), reason="no /sys"),
        ],
    ),
    # ---- --scenario: OS errors, empty / binary / non-UTF-8 files ------------------------
    Case(
        "scenario-missing", [*JM, "--scenario", "{dir}/nope.toml"], ("scenario file", "nope.toml")
    ),
    Case("scenario-is-a-folder", ["--scenario", "{dir}", *FAST], ("{dir}", "directory")),
    Case("scenario-empty", _file(), ("{scenario}", "empty"), ""),
    Case("scenario-only-comments", _file(), ("{scenario}", "empty"), "# nothing here\n\n"),
    Case("scenario-binary", _file(), ("{scenario}", "UTF-8"), b"\x00\x01\x02\xff\xfe[robot]"),
    Case(
        "scenario-latin1",
        _file(),
        ("{scenario}", "UTF-8"),
        (GOOD_FILE + 'description = "caf\xe9"\n').encode("latin-1"),
    ),
    Case("scenario-utf16", _file(), ("{scenario}", "UTF-8"), GOOD_FILE.encode("utf-16")),
    Case(
        "scenario-unreadable",
        _file(),
        ("{scenario}", "cannot read"),
        GOOD_FILE,
        setup=_unreadable,
        marks=pytest.mark.skipif(IS_ROOT, reason="root reads unreadable files"),
    ),
    Case("scenario-invalid-toml", _file(), ("{scenario}", "not valid TOML"), "[task\nkind = 1"),
    Case(
        "scenario-no-robot",
        _file(),
        ("{scenario}", "[robot]"),
        '[task]\nkind = "sine"\nduration_s = 0.2\n',
    ),
    Case("scenario-no-task", _file(), ("{scenario}", "[task]"), '[robot]\nname = "joint_module"\n'),
    Case("scenario-no-robot-no-task", _file(), ("{scenario}", "[robot]", "[task]"), 'name = "x"\n'),
    Case(
        "scenario-name-table",
        _file(),
        ("{scenario}", "name must be a string"),
        'name = {first = "a"}\n' + GOOD_FILE,
    ),
    Case(
        "scenario-name-number",
        _file(),
        ("{scenario}", "name must be a string"),
        "name = 3\n" + GOOD_FILE,
    ),
    Case(
        "scenario-robot-name-list",
        _file(),
        ("{scenario}", "robot.name"),
        '[robot]\nname = ["panda"]\n[task]\nduration_s = 0.2\n',
    ),
    Case("scenario-unknown-top-key", _file(), ("{scenario}", "'tsak'"), "tsak = 1\n" + GOOD_FILE),
    Case(
        "scenario-unknown-task-key",
        _file(),
        ("{scenario}", "'perod_s'", "[task]"),
        GOOD_FILE + "perod_s = 4\n",
    ),
    Case(
        "scenario-task-not-a-table",
        _file(),
        ("{scenario}", "[task]", "table"),
        'task = "sine"\n[robot]\nname = "joint_module"\n',
    ),
    Case(
        "scenario-unknown-robot",
        _file(),
        ("{scenario}", "robot", "'kuka'"),
        '[robot]\nname = "kuka"\n[task]\nduration_s = 0.2\n',
    ),
    Case(
        "scenario-empty-robot-name",
        _file(),
        ("{scenario}", "robot", "''"),
        '[robot]\nname = ""\n[task]\nduration_s = 0.2\n',
    ),
    Case(
        "scenario-robot-options-unknown-key",
        _file(),
        ("{scenario}", "robot.options", "'foo'"),
        '[robot]\nname = "joint_module"\noptions = {foo = 1}\n[task]\nduration_s = 0.2\n',
    ),
    Case(
        "scenario-robot-options-panda-unknown-key",
        _file(),
        ("{scenario}", "robot.options", "'module'"),
        '[robot]\nname = "panda"\noptions = {module = "large"}\n[task]\nduration_s = 0.2\n',
    ),
    Case(
        "scenario-robot-options-not-table",
        _file(),
        ("{scenario}", "robot.options"),
        '[robot]\nname = "joint_module"\noptions = [1]\n[task]\nduration_s = 0.2\n',
    ),
    Case(
        "scenario-robot-home-length",
        _file(),
        ("{scenario}", "robot.home"),
        '[robot]\nname = "joint_module"\nhome = [0.0, 0.1]\n[task]\nduration_s = 0.2\n',
    ),
    Case(
        "scenario-duration-below-dt",
        _file(),
        ("{scenario}", "duration_s", "control period"),
        '[robot]\nname = "joint_module"\n[task]\nduration_s = 0.0005\n',
    ),
    Case(
        "scenario-duration-not-multiple",
        _file(),
        ("{scenario}", "duration_s", "whole number"),
        '[robot]\nname = "joint_module"\n[task]\nduration_s = 0.2005\n',
    ),
    Case(
        "scenario-duration-1e5",
        _file(),
        ("{scenario}", "GB"),
        '[robot]\nname = "joint_module"\n[task]\nduration_s = 1e5\n',
    ),
    Case(
        "scenario-period-two-dt",
        _file(),
        ("{scenario}", "period_s", "2 dt"),
        GOOD_FILE + "period_s = 0.002\n",
    ),
    Case(
        "scenario-period-list-two-dt",
        _file(),
        ("{scenario}", "period_s", "2 dt"),
        PANDA_FILE + "period_s = [4.0, 4.0, 4.0, 0.001, 4.0, 4.0, 4.0]\n",
    ),
    Case(
        "scenario-p2p-move-longer",
        _file(),
        ("{scenario}", "move_s", "duration_s"),
        '[robot]\nname = "joint_module"\n[task]\nkind = "p2p"\nmove_s = 1.0\nduration_s = 0.2\n',
    ),
    Case(
        "scenario-payload-1e6",
        _file(),
        ("{scenario}", "plant.payload_kg", "joint1", "torque limit"),
        GOOD_FILE.replace("\n\n", "\nrated_payload_kg = 1e7\n\n", 1)
        + "[plant]\npayload_kg = 1e6\n",
    ),
    Case(
        "scenario-payload-1e6-panda",
        _file(),
        ("{scenario}", "plant.payload_kg", "rated"),
        PANDA_FILE + "[plant]\npayload_kg = 1e6\n",
    ),
    Case(
        "scenario-nominal-payload-1e6-panda",
        _file(),
        ("{scenario}", "nominal.payload_kg", "rated"),
        PANDA_FILE + "[nominal]\npayload_kg = 1e6\n",
    ),
    Case(
        "scenario-plant-not-a-table",
        _file(),
        ("{scenario}", "plant"),
        "plant = [1]\n" + GOOD_FILE,
    ),
    Case(
        "scenario-plant-a-string",
        _file(),
        ("{scenario}", "plant"),
        'plant = "circle"\n' + GOOD_FILE,
    ),
    Case(
        "scenario-p2p-move-tiny",
        _file(),
        ("{scenario}", "task.move_s"),
        '[robot]\nname = "joint_module"\n[task]\nkind = "p2p"\nmove_s = 1e-300\nduration_s = 0.2\n',
    ),
    Case(
        "scenario-urdf-joints-a-number",
        _file(),
        ("{scenario}", "robot.joints"),
        '[robot]\nurdf = "arm.urdf"\njoints = 1.5\n[task]\nduration_s = 0.2\n',
    ),
    Case(
        "scenario-dt-too-large",
        _file(),
        ("{scenario}", "simulation.dt"),
        GOOD_FILE + "[simulation]\ndt = 0.1\n",
    ),
    Case(
        "scenario-substeps-float",
        _file(),
        ("{scenario}", "simulation.plant_substeps"),
        GOOD_FILE + "[simulation]\nplant_substeps = 2.5\n",
    ),
    Case(
        "scenario-substeps-beyond-any-run",
        _file(),
        ("{scenario}", "simulation.plant_substeps must be at most 1000"),
        GOOD_FILE + "[simulation]\nplant_substeps = 1180591620717411303424\n",  # 2**70: hung
    ),
    Case(
        "scenario-max-log-gb-huge",
        _file(),
        ("{scenario}", "simulation.max_log_gb"),
        GOOD_FILE + "[simulation]\nmax_log_gb = 1e300\n",
    ),
    # ---- controllers in a file ------------------------------------------------------------
    Case(
        "scenario-gains-string",
        _file(),
        ("{scenario}", "controllers.pid", "kp", "'10'"),
        GOOD_FILE + '[controllers.pid]\nkp = "10"\n',
    ),
    Case(
        "scenario-gains-string-list",
        _file(),
        ("{scenario}", "controllers.ctc", "kd"),
        GOOD_FILE + '[controllers.ctc]\nkd = ["1"]\n',
    ),
    Case(
        "scenario-gains-bool",
        _file(),
        ("{scenario}", "controllers.pid", "kp"),
        GOOD_FILE + "[controllers.pid]\nkp = true\n",
    ),
    Case(
        "scenario-gains-nan",
        _file(),
        ("{scenario}", "controllers.pid", "kp", "finite"),
        GOOD_FILE + "[controllers.pid]\nkp = nan\n",
    ),
    Case(
        "scenario-gains-unknown-key",
        _file(),
        ("{scenario}", "controllers.pid", "'kq'"),
        GOOD_FILE + "[controllers.pid]\nkq = 1.0\n",
    ),
    Case(
        "scenario-gains-wrong-length",
        _file(),
        ("{scenario}", "controllers.pid", "kp"),
        GOOD_FILE + "[controllers.pid]\nkp = [1.0, 2.0]\n",
    ),
    Case(
        "scenario-unknown-controller",
        ["--scenario", "{scenario}", "--no-plots", "--no-animation"],
        ("{scenario}", "'pdi'"),
        GOOD_FILE + "[controllers.pdi]\n",
    ),
    Case(
        "scenario-kappa-on-pid",
        _file(),
        ("{scenario}", "controllers.pid", "kappa"),
        GOOD_FILE + "[controllers.pid]\nkappa = 5.0\n",
    ),
    # ---- module data: [plant.modules] / [nominal.modules] ---------------------------------
    Case(
        "modules-bad-key",
        _file(),
        ("{scenario}", "plant.modules", "'bogus'"),
        GOOD_FILE + "[plant.modules]\nbogus = 1.0\n",
    ),
    Case(
        "modules-bad-key-nominal",
        _file(),
        ("{scenario}", "nominal.modules", "'Rr'"),
        GOOD_FILE + "[nominal.modules]\nRr = 1.0\n",
    ),
    Case(
        "modules-not-a-table",
        _file(),
        ("{scenario}", "plant.modules"),
        GOOD_FILE + "[plant]\nmodules = 1.0\n",
    ),
    Case(
        "modules-string-value",
        _file(),
        ("{scenario}", "plant.modules.R"),
        GOOD_FILE + '[plant.modules]\nR = "big"\n',
    ),
    Case(
        "modules-empty-list",
        _file(),
        ("{scenario}", "plant.modules.f_v"),
        GOOD_FILE + "[plant.modules]\nf_v = []\n",
    ),
    Case(
        "modules-wrong-length",
        _file(),
        ("{scenario}", "plant.modules.R", "joint1"),
        GOOD_FILE + "[plant.modules]\nR = [0.3, 0.3]\n",
    ),
    Case(
        "modules-wrong-length-panda",
        _file(),
        ("{scenario}", "plant.modules.k_t", "panda_joint1", "panda_joint7"),
        PANDA_FILE + "[plant.modules]\nk_t = [0.1, 0.1]\n",
    ),
    Case(
        "modules-negative",
        _file(),
        ("{scenario}", "plant.modules", "R", "'joint1'"),
        GOOD_FILE + "[plant.modules]\nR = -1.0\n",
    ),
    Case(
        "modules-negative-one-joint-panda",
        _file(),
        ("{scenario}", "plant.modules", "f_v", "'panda_joint4'"),
        PANDA_FILE + "[plant.modules]\nf_v = [1.0, 1.0, 1.0, -1.0, 1.0, 1.0, 1.0]\n",
    ),
    Case(
        "modules-negative-nominal",
        _file(),
        ("{scenario}", "nominal.modules", "k_t", "'joint1'"),
        GOOD_FILE + "[nominal.modules]\nk_t = -0.1\n",
    ),
    Case(
        "modules-nan",
        _file(),
        ("{scenario}", "plant.modules.ratio", "finite"),
        GOOD_FILE + "[plant.modules]\nratio = nan\n",
    ),
    # ---- a module data file of one's own (robot.options.modules_file) ---------------------
    Case(
        "modules-file-missing",
        _file(),
        ("{scenario}", "joint-module file", "nope.toml"),
        _modules_file_scenario("nope.toml"),
    ),
    Case(
        "modules-file-missing-table",
        _file(),
        ("{scenario}", "missing_table.toml", "modules.small", "motor"),
        _modules_file_scenario("missing_table.toml"),
        setup=_bad_modules_files,
    ),
    Case(
        "modules-file-latin1",
        _file(),
        ("{scenario}", "latin1.toml", "UTF-8"),
        _modules_file_scenario("latin1.toml"),
        setup=_bad_modules_files,
    ),
    Case(
        "modules-file-negative",
        _file(),
        ("{scenario}", "negative.toml", "modules.tbm6025_csf17", "R"),
        _modules_file_scenario("negative.toml"),
        setup=_bad_modules_files,
    ),
    Case(
        "modules-file-unknown-key",
        _file(),
        ("{scenario}", "unknown_key.toml", "'motr'"),
        _modules_file_scenario("unknown_key.toml"),
        setup=_bad_modules_files,
    ),
    Case(
        "modules-file-a-folder",
        _file(),
        ("{scenario}", "a_folder.toml", "directory"),
        _modules_file_scenario("a_folder.toml"),
        setup=_bad_modules_files,
    ),
    Case(
        "modules-file-not-a-string",
        _file(),
        ("{scenario}", "modules_file"),
        '[robot]\nname = "panda"\noptions = {modules_file = 3}\n[task]\nduration_s = 0.2\n',
    ),
    Case(
        "robot-options-modules-a-number",
        _file(),
        ("{scenario}", "robot.options.modules"),
        '[robot]\nname = "panda"\noptions = {modules = 5}\n[task]\nduration_s = 0.2\n',
    ),
    Case(
        "modules-file-unknown-module",
        _file(),
        ("{scenario}", "joint module", "'nope'"),
        '[robot]\nname = "joint_module"\noptions = {module = "nope"}\n[task]\nduration_s = 0.2\n',
    ),
    # ---- a user's code that fails where it is imported or built (issue 19, item 4) --------
    Case(
        "import-path-syntax-error",
        [*JM, "--controller", "bad_syntax:C"],
        ("controller 'bad_syntax:C'", "SyntaxError", "bad_syntax.py, line 2"),
        setup=_user_modules,
    ),
    Case(
        "import-path-raises-at-import",
        [*JM, "--controller", "bad_raises:C"],
        ("controller 'bad_raises:C'", "RuntimeError: no licence server", "bad_raises.py, line 2"),
        setup=_user_modules,
    ),
    Case(
        "import-path-its-import-fails",
        [*JM, "--controller", "bad_imports:C"],
        (
            "controller 'bad_imports:C'",
            "No module named 'bad_not_installed_anywhere'",
            "bad_imports.py, line 2",
        ),
        setup=_user_modules,
    ),
    Case(
        "import-path-abstract-controller",
        [*JM, "--controller", "bad_controllers:Abstract"],
        ("controller 'bad_controllers:Abstract'", "does not define compute"),
        setup=_user_modules,
    ),
    Case(
        "import-path-init-raises",
        [*JM, "--controller", "bad_controllers:Fails"],
        (
            "controller 'bad_controllers:Fails'",
            "ValueError: no torque table",
            "bad_controllers.py, line 13, in __init__",
        ),
        setup=_user_modules,
    ),
    Case(
        "import-path-gains-check-raises",
        _file("--controller", "bad_controllers:Fails"),
        (
            "{scenario}",
            "controllers.bad_controllers:Fails",
            "ValueError: kp < 0",
            "bad_controllers.py, line 8, in __post_init__",
        ),
        GOOD_FILE + '[controllers."bad_controllers:Fails"]\nkp = -1.0\n',
        setup=_user_modules,
    ),
    Case(
        "import-path-constraint-factory-raises",
        [*CUSTOM, "bad_constraints:factory_fails"],
        (
            "task.constraint 'bad_constraints:factory_fails'",
            "ValueError: no such tool",
            "bad_constraints.py, line 8, in factory_fails",
        ),
        setup=_user_modules,
    ),
    Case(
        "import-path-constraint-returns-none",
        [*CUSTOM, "bad_constraints:returns_none"],
        (
            "task.constraint 'bad_constraints:returns_none'",
            "returned NoneType",
            "not a cobot_uk.constraints.Constraint",
        ),
        setup=_user_modules,
    ),
    Case(
        "import-path-constraint-evaluate-raises",
        [*CUSTOM, "bad_constraints:EvaluateFails"],
        (
            "EvaluateFails.evaluate(state, 0.0) raised ZeroDivisionError",
            "bad_constraints.py, line 6, in evaluate",
        ),
        setup=_user_modules,
    ),
    Case(
        "import-path-scenario-constraint-raises-at-import",
        _file(),
        (
            "{scenario}",
            "task.constraint 'bad_scenario_raises:f'",
            "RuntimeError: no licence",
            "bad_scenario_raises.py, line 1",
        ),
        '[robot]\nname = "joint_module"\n[task]\nkind = "custom"\nduration_s = 0.2\n'
        'constraint = "bad_scenario_raises:f"\n',
        setup=_user_modules,
    ),
    # ---- bad recorded references (issue 19, items 5 to 7) ---------------------------------
    Case(
        "reference-npz-two-lengths",
        [*REFERENCE, "{dir}/two_lengths.npz"],
        ("{dir}/two_lengths.npz", "'panda_joint3'", "has 39 samples where 'time' has 40"),
        setup=_reference_files,
    ),
    Case(
        "reference-npy-renamed",
        [*REFERENCE, "{dir}/renamed.npz"],
        ("{dir}/renamed.npz", "is a .npy file"),
        setup=_reference_files,
    ),
    Case(
        "reference-npz-truncated",
        [*REFERENCE, "{dir}/truncated.npz"],
        ("{dir}/truncated.npz", "the zip is damaged or cut short"),
        setup=_reference_files,
    ),
    Case(
        "reference-npz-pickle",
        [*REFERENCE, "{dir}/pickle.npz"],
        ("{dir}/pickle.npz", "'panda_joint1'", "holds Python objects"),
        setup=_reference_files,
    ),
    Case(
        "reference-npz-zero-length",
        [*REFERENCE, "{dir}/zero.npz"],
        ("{dir}/zero.npz", "the file is empty"),
        setup=_reference_files,
    ),
    Case(
        "reference-npz-member-not-npy",
        [*REFERENCE, "{dir}/not_npy.npz"],
        ("{dir}/not_npy.npz", "member 'time.npy' is not a .npy array"),
        setup=_reference_files,
    ),
    Case(
        "reference-npz-text-member",
        [*REFERENCE, "{dir}/text_member.npz"],
        ("{dir}/text_member.npz", "member 'readme.txt' is not a .npy array"),
        setup=_reference_files,
    ),
    Case(
        "reference-csv-accelerations-without-velocities",
        [*REFERENCE, "{dir}/acc_only.csv"],
        ("{dir}/acc_only.csv", "'panda_joint1_acc'", "give panda_joint1_vel", "panda_joint7_vel"),
        setup=_reference_files,
    ),
    Case(
        "reference-csv-latin1",
        [*REFERENCE, "{dir}/latin1.csv"],
        ("{dir}/latin1.csv", "not UTF-8 text", "(line 1) is 0xfc"),
        setup=_reference_files,
    ),
    Case(
        "reference-csv-200k-columns",
        [*REFERENCE, "{dir}/wide.csv"],
        ("{dir}/wide.csv", "'s0'", "unknown column", "199999 more"),
        setup=_reference_files,
    ),
    Case(
        "reference-csv-nan-time",
        [*REFERENCE, "{dir}/nan.csv"],
        ("{dir}/nan.csv", "'time'", "row 11 (line 12)", "nan is not a finite time"),
        setup=_reference_files,
    ),
    Case(
        "reference-a-folder",
        [*REFERENCE, "{dir}/a_folder.csv"],
        ("{dir}/a_folder.csv", "is a directory"),
        setup=_reference_files,
    ),
    Case(
        "reference-cutoff-above-nyquist",
        [*REFERENCE, "{dir}/good.csv", "--cutoff", "1e9"],
        ("{dir}/good.csv", "--cutoff", "Nyquist frequency 50 Hz", "rate is 100 Hz"),
        setup=_reference_files,
    ),
    Case(
        "scenario-cutoff-above-nyquist",
        _file(),
        ("{scenario}", "{dir}/good.csv", "task.cutoff_hz", "= 1e+06 Hz", "Nyquist frequency 50 Hz"),
        '[robot]\nname = "panda"\n[task]\nkind = "file"\nreference = "good.csv"\ncutoff_hz = 1e6\n',
        setup=_reference_files,
    ),
    # ---- fuzz classes D, F1, I, J, L, R (issue 19): a user's gains, absurd values, URDFs ----
    Case(
        "user-gains-default-nan",
        [*JM, "--controller", "bad_gains:NanDefault"],
        ("controllers.bad-gains-pd", "kp must be finite"),
        setup=_user_modules,
    ),
    *(
        Case(
            f"user-gains-set-{label}",
            [
                *JM,
                "--controller",
                "bad_gains:PD",
                "--set",
                f'controllers."bad_gains:PD".kp={value}',
            ],
            ('--set controllers."bad_gains:PD".kp', "controllers.bad_gains:PD", *expected),
            setup=_user_modules,
        )
        for label, value, expected in (
            ("nan", "nan", ("kp must be finite",)),
            ("inf", "-inf", ("kp must be finite",)),
            ("string", "'x'", ("kp must be a real number", "'x'")),
            ("list", "[1, 2]", ("kp must be a number", "one number", "[1, 2]")),
        )
    ),
    Case(
        "user-gains-list-of-strings-in-a-file",
        _file("--controller", "bad_gains:PD"),
        ("{scenario}", "controllers.bad_gains:PD", "kd must be a number or a list of numbers"),
        GOOD_FILE + '[controllers."bad_gains:PD"]\nkd = ["a", "b"]\n',
        setup=_user_modules,
    ),
    Case(
        "module-ratio-1e308",
        [*JM, "--set", "plant.modules.ratio=1e308"],
        ("plant.modules", "reducer.ratio must be at most 10000"),
    ),
    Case(
        "module-k_t-1e308-nominal",
        [*JM, "--set", "nominal.modules.k_t=1e308"],
        ("nominal.modules", "motor.k_t must be at most 100"),
    ),
    Case(
        "module-k_t-scaled-beyond-its-range",
        [*JM, "--set", "plant.modules.k_t=50", "--set", "plant.k_t_scale=10"],
        ("plant.k_t_scale = 10", "joint 'joint1'", "motor.k_t must be at most 100"),
    ),
    Case(
        "plant-scale-1e308",
        [*JM, "--set", "plant.friction_scale=1e308"],
        ("plant.friction_scale must be in (0.0, 100.0]",),
    ),
    Case(
        "scenario-500-nested-inline-tables",
        _file(),
        ("{scenario}", "nested too deeply"),
        GOOD_FILE + "x = " + "{a = " * 500 + "1" + "}" * 500 + "\n",
    ),
    Case(
        "time-scale-1e308",
        [*REFERENCE, "{dir}/good.csv", "--time-scale", "1e308"],
        ("{dir}/good.csv", "--time-scale", "task.time_scale 1e+308", "more than any run can log"),
        setup=_reference_files,
    ),
    *(
        Case(
            f"time-scale-{value}",
            [*REFERENCE, "{dir}/good.csv", "--time-scale", value],
            (
                "{dir}/good.csv",
                "task.time_scale 1e-",
                "less than one control period",
                "give a larger time scale (--time-scale, task.time_scale)",
            ),
            setup=_reference_files,
        )
        for value in ("1e-6", "1e-308")
    ),
    *(
        Case(
            f"urdf-{stem}",
            [*URDF_ARM, f"{{dir}}/{stem}.urdf"],
            (f"{{dir}}/{stem}.urdf", *parts),
            setup=_urdfs,
        )
        for stem, parts in URDF_REFUSALS.items()
    ),
    Case(
        "scenario-registered-name-and-urdf",
        _file(),
        ("{scenario}", "robot.name = 'joint_module'", "robot.urdf", "give one of them"),
        '[robot]\nname = "joint_module"\nurdf = "arm.urdf"\n[task]\nkind = "sine"\n'
        "duration_s = 0.2\n",
        setup=_urdfs,
    ),
    Case(
        "controller-empty-entry",
        [*JM, "--controller", "pid,,ctc"],
        ("--controller 'pid,,ctc'", "empty controller name"),
    ),
    Case("controller-trailing-comma", [*JM, "--controller", "pid,"], ("--controller 'pid,'",)),
    Case(
        "scenario-fixed-joints-twice",
        _file(),
        ("{scenario}", "robot.fixed_joints names j1 more than once"),
        '[robot]\nurdf = "arm.urdf"\nfixed_joints = ["j1", "j1"]\n[task]\nkind = "sine"\n'
        "duration_s = 0.2\n",
        setup=_urdfs,
    ),
    Case(
        "package-dir-missing",
        [*URDF_ARM, "{dir}/arm.urdf", "--set", 'robot.package_dirs=["{dir}/nonexistent"]'],
        ("robot.package_dirs", "{dir}/nonexistent is not a folder"),
        setup=_urdfs,
    ),
    # ---- flags contradicting a file -------------------------------------------------------
    Case("scenario-and-robot-flag", _file("--robot", "panda"), ("--robot", "panda")),
    Case("scenario-and-task-flag", _file("--task", "step"), ("--task", "step")),
    Case(
        "scenario-step-and-amplitude",
        _file("--amplitude", "5"),
        ("--amplitude", "step"),
        '[robot]\nname = "joint_module"\n[task]\nkind = "step"\nduration_s = 0.2\n',
    ),
]
# rows that name {scenario} without a content of their own read the good file
for _case in CASES:
    if _case.scenario is None and "{scenario}" in _case.argv:
        _case.scenario = GOOD_FILE


def _fill(text: str, case_dir: Path) -> str:
    return text.replace("{scenario}", str(case_dir / "s.toml")).replace("{dir}", str(case_dir))


@pytest.mark.parametrize("case", [c.param() for c in CASES])
def test_bad_input_exits_2_with_one_error_and_writes_nothing(case, tmp_path, monkeypatch, capsys):
    case_dir = tmp_path / "case"
    case_dir.mkdir()
    monkeypatch.chdir(case_dir)  # --out "" or "." would land here: it is watched too
    if case.scenario is not None:
        path = case_dir / "s.toml"
        if isinstance(case.scenario, bytes):
            path.write_bytes(case.scenario)
        else:
            path.write_text(_fill(case.scenario, case_dir))
    if case.setup is not None:
        modules = case.setup(case_dir)
        if modules is not None:  # a folder of the user's modules, beside the case's own
            monkeypatch.syspath_prepend(str(modules))
            monkeypatch.setattr("sys.dont_write_bytecode", True)
    argv = [_fill(a, case_dir) for a in case.argv]
    if "--out" not in argv:
        argv += ["--out", str(case_dir / "out")]
    before = tree(case_dir)
    try:
        code = run_main(argv)
    finally:
        for p in (case_dir / "s.toml", case_dir / "ro"):
            if p.exists():
                p.chmod(0o700)
    err = capsys.readouterr().err
    assert code == 2, err
    assert_one_error(err, tuple(_fill(e, case_dir) for e in case.expected))
    assert tree(case_dir) == before  # no out/, .out.tmp-*, .out.lock, runs/
    assert not Path("/proc/cobot_uk_out").exists() and not Path("/sys/cobot_uk_out").exists()


def test_an_empty_out_is_refused_as_an_empty_name(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "keep.txt").write_text("x")
    assert run_main([*JM, "--out", ""]) == 2
    assert_one_error(capsys.readouterr().err, ("--out", "name is empty"))
    assert tree(tmp_path) == {"keep.txt"}


def test_an_absurd_module_value_is_not_a_traceback(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "s.toml"
    path.write_text(GOOD_FILE + "[plant.modules]\nL = 1e300\n")
    code = run_main(["--scenario", str(path), *FAST, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code in (1, 2)
    line = assert_one_error(err, ())
    if code == 2:  # refused as input: naming the field, nothing written
        assert "plant.modules" in line and "L" in line
        assert tree(tmp_path) == {"s.toml"}


# flags argparse refuses: exit 2 (SystemExit), one 'error:' line naming the flag, nothing made
FLAG_CASES = [
    (["--payload", "-1"], "--payload"),
    (["--payload", "inf"], "--payload"),
    (["--payload", "1e999"], "--payload"),
    (["--amplitude", "nan"], "--amplitude"),
    (["--period", "0"], "--period"),
    (["--period", "-4"], "--period"),
    (["--duration", ""], "--duration"),
    (["--duration", "ten"], "--duration"),
    (["--initial-offset", "1,2"], "--initial-offset"),
    (["--seed", "1.5"], "--seed"),
    (["--seed", "-3"], "--seed"),
    (["--seed", str(2**70)], "--seed must be in [0, 2**63 - 1]"),
    (["--seed", str(2**63)], "--seed must be in [0, 2**63 - 1]"),
    (["--size", "0"], "--size"),
    (["--speed", "-0.1"], "--speed"),
    (["--centre", "0,0"], "--centre"),
    (["--centre", "0,0,nan"], "--centre"),
    (["--plane", "0,0"], "--plane"),
    (["--modules", "a,,b"], "--modules"),
    (["--fixed-joints", "j1,j1"], "--fixed-joints names j1 more than once"),
    (["--fixed-joints", "j1,,j2"], "--fixed-joints takes joint names J1,J2,... or none"),
    (["--modules", "j1=a=b"], "--modules"),
    (["--robot", "kuka"], "--robot"),
    (["--task", "spiral"], "--task"),
    # a link's mass scaled to nothing: MuJoCo's "inertia must have positive eigenvalues" was
    # all it said; now the key and its range
    (["--set", "plant.mass_scale=1e-300"], "plant.mass_scale must be in [0.01, 100.0], got"),
    (["--set", "plant.mass_scale=0.001"], "plant.mass_scale must be in [0.01, 100.0], got"),
    (["--controller", "pid,"], "--controller 'pid,': an empty controller name between commas"),
]


@pytest.mark.parametrize(("flags", "flag"), FLAG_CASES, ids=[" ".join(f) for f, _ in FLAG_CASES])
def test_bad_flag_values_exit_2_naming_the_flag(flags, flag, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code = run_main([*JM, *flags, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    lines = [line for line in err.splitlines() if "error:" in line]
    assert len(lines) == 1 and flag in lines[0], err
    assert tree(tmp_path) == set()


# ---- the campaign and reproduction commands: refused before the first write or job --------

CAMPAIGN = ["--robot", "joint_module", "--controller", "pid", "--samples", "2", "--no-plots",
            "--backend", "serial"]  # fmt: skip
CAMPAIGN_CASES = [
    (["--duration", "1e6"], ("campaign.duration_s = 1e+06 s", "GB", "more than")),
    (["--duration", "1.0005"], ("campaign.duration_s = 1.0005 s", "whole number", "0.001 s")),
    (["--samples", "1000000000"], ("campaign.samples = 1000000000", "TB of memory", "plants fit")),
    (["--samples", "1000000000", "--controller", "pid,ctc"], ("2000000000 runs",)),
    (["--controller", "pid,,ctc"], ("--controller 'pid,,ctc'", "empty controller name")),
]


@pytest.mark.parametrize(("flags", "expected"), CAMPAIGN_CASES,
                         ids=[" ".join(f) for f, _ in CAMPAIGN_CASES])  # fmt: skip
def test_a_campaign_no_run_of_which_can_be_made_exits_2_and_writes_nothing(
    flags, expected, tmp_path, monkeypatch, capsys
):
    from cobot_uk.cli.campaign import main as campaign_main
    from cobot_uk.experiments import campaign as engines

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(engines, "run_job", _no_job)
    code = run_with(campaign_main, [*CAMPAIGN, *flags, "--out", str(tmp_path / "out")])
    assert code == 2
    assert_one_error(capsys.readouterr().err, expected)
    assert tree(tmp_path) == set()  # no campaign.json, no lock


def _no_job(job):
    raise AssertionError("a job ran before its input was checked")


CAMPAIGN_TOP = ('[campaign]\nrobot = "joint_module"\ncontrollers = ["pid"]\nsamples = 2\n'
                "duration_s = 0.2\n")  # fmt: skip
# a campaign file's refusals (fuzz class M): each names the file and the key at fault
CAMPAIGN_FILE_CASES = [
    pytest.param(
        "[distributions]\nfriction_scale = { low = 0.5, high = 1.5 }\n",
        [],
        ("needs the table [campaign]",),
        id="no-campaign-table",
    ),
    pytest.param(
        CAMPAIGN_TOP.replace("joint_module", "r2d2"),
        [],
        ("campaign.robot: unknown robot 'r2d2'",),
        id="unknown-robot",
    ),
    pytest.param(
        CAMPAIGN_TOP + 'task = "dance"\n',
        [],
        ("campaign.task: unknown task 'dance'",),
        id="unknown-task",
    ),
    pytest.param(
        CAMPAIGN_TOP.replace('"pid"', '"nosuch"'),
        [],
        ("campaign.controllers: unknown controller 'nosuch'",),
        id="unknown-controller",
    ),
    pytest.param(
        CAMPAIGN_TOP.replace("0.2", "0.2004"),
        [],
        ("campaign.duration_s = 0.2004 s", "whole number"),
        id="duration-not-multiple",
    ),
    pytest.param(
        CAMPAIGN_TOP.replace("samples = 2", "samples = 1180591620717411303424"),
        [],
        ("campaign.samples = 1180591620717411303424", "memory"),
        id="samples-2**70",
    ),
    pytest.param(
        CAMPAIGN_TOP + "[distributions]\npayload_kg = [0.0, 1000.0]\n",
        [],
        ("distributions.payload_kg.high = 1000 kg", "rated payload"),
        id="payload-beyond-rating",
    ),
    pytest.param(
        CAMPAIGN_TOP + "[distributions]\nfriction_scale = [0.5, 1e308]\n",
        [],
        ("distributions.friction_scale.high = 1e+308", "of joint1 to inf"),
        id="scale-overflows",
    ),
]


@pytest.mark.parametrize(("text", "flags", "expected"), CAMPAIGN_FILE_CASES)
def test_a_campaign_file_refusal_names_the_file_and_the_key(
    text, flags, expected, tmp_path, monkeypatch, capsys, recwarn
):
    from cobot_uk.cli.campaign import main as campaign_main
    from cobot_uk.experiments import campaign as engines

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(engines, "run_job", _no_job)
    path = tmp_path / "c.toml"
    path.write_text(text)
    code = run_with(campaign_main, ["--campaign", str(path), *flags, "--no-plots", "--backend",
                                    "serial", "--out", str(tmp_path / "out")])  # fmt: skip
    assert code == 2
    line = assert_one_error(capsys.readouterr().err, expected)
    assert line.startswith(f"error: {path}: "), line
    assert tree(tmp_path) == {"c.toml"}  # no campaign.json, no lock
    assert not [w for w in recwarn if "overflow" in str(w.message)]  # no RuntimeWarning


def test_a_flag_that_overrides_a_campaign_file_is_named_in_place_of_the_file(
    tmp_path, monkeypatch, capsys
):
    from cobot_uk.cli.campaign import main as campaign_main
    from cobot_uk.experiments import campaign as engines

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(engines, "run_job", _no_job)
    path = tmp_path / "c.toml"
    path.write_text(CAMPAIGN_TOP)
    for flags, expected in (
        (["--robot", "r2d2"], "error: --robot: campaign.robot: unknown robot"),
        (["--duration", "0.2004"], "error: --duration: campaign.duration_s"),
    ):
        code = run_with(campaign_main, ["--campaign", str(path), *flags, "--no-plots",
                                        "--out", str(tmp_path / "out")])  # fmt: skip
        assert code == 2
        assert assert_one_error(capsys.readouterr().err, ()).startswith(expected)


def test_reproduce_refuses_a_file_that_is_not_a_fronts_file_before_its_first_job(
    tmp_path, monkeypatch, capsys
):
    from cobot_uk.cli.reproduce_paper import main as reproduce_main
    from cobot_uk.experiments import campaign as engines

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(engines, "run_job", _no_job)
    for name, content in (("README.md", "# not JSON\n"), ("list.json", "[1, 2]"), ("dir", None)):
        path = tmp_path / "in" / name
        path.parent.mkdir(exist_ok=True)
        path.mkdir() if content is None else path.write_text(content)
        code = run_with(reproduce_main, ["--fronts", str(path), "--out", str(tmp_path / "out"),
                                         "--engine", "serial"])  # fmt: skip
        assert code == 2, name
        assert_one_error(capsys.readouterr().err, ("--fronts", str(path)))
    assert tree(tmp_path) == {"in", "in/README.md", "in/list.json", "in/dir"}


def _shipped_fronts() -> dict:
    import json

    from cobot_uk.paper.fronts import FRONTS_FILE

    return json.loads(FRONTS_FILE.read_text())


def _edit(change):
    """The shipped fronts file's JSON with ``change(doc)`` applied (it edits in place, or
    returns the new document)."""

    def make():
        doc = _shipped_fronts()
        out = change(doc)
        return doc if out is None else out

    return make


_PID = ("fronts", "paper_step", "pid")
# a fronts file that is not one (fuzz class Q): refused naming the file and the key
FRONTS_CASES = [
    pytest.param(_edit(lambda d: []), ("the file: must be a JSON object",), id="a-list"),
    pytest.param(_edit(lambda d: {}), ("fronts: missing",), id="empty-object"),
    pytest.param(_edit(lambda d: d.pop("tuned") and None), ("tuned: missing",), id="no-tuned"),
    pytest.param(
        _edit(lambda d: d.update(fronts=[])),
        ("fronts: must be a table, got a list",),
        id="fronts-a-list",
    ),
    pytest.param(
        _edit(lambda d: d.update(fronts={})),
        ("fronts.paper_step.uk-arc: missing", "fronts command"),
        id="fronts-empty",
    ),
    pytest.param(
        _edit(lambda d: d["fronts"]["paper_sine"].pop("pid") and None),
        ("fronts.paper_sine.pid: missing",),
        id="no-pid-on-sine",
    ),
    pytest.param(
        _edit(lambda d: d["tuned"]["paper_sine"].pop("smc") and None),
        ("tuned.paper_sine.smc: missing",),
        id="no-tuned-smc",
    ),
    pytest.param(
        _edit(
            lambda d: d["fronts"]["paper_step"]["pid"]["evaluations"][3].update(values=[1.0, 2.0])
        ),
        ("fronts.paper_step.pid.evaluations[3].values", "must be 3 numbers", "[1.0, 2.0]"),
        id="values-of-two",
    ),
    pytest.param(
        _edit(
            lambda d: d["fronts"]["paper_step"]["pid"]["evaluations"][0].update(
                values=[float("nan")] * 3
            )
        ),
        (
            "fronts.paper_step.pid.evaluations[0].values",
            "[NaN, NaN, NaN] of a completed run",
            "finite",
        ),
        id="nan-values",
    ),
    pytest.param(
        _edit(lambda d: d["tuned"]["paper_step"]["pid"].update(values=None)),
        ("tuned.paper_step.pid.values", "got null"),
        id="values-null",
    ),
    pytest.param(
        _edit(lambda d: d["fronts"]["paper_step"]["pid"].update(evaluations={})),
        ("fronts.paper_step.pid.evaluations: must be a list",),
        id="evaluations-table",
    ),
    pytest.param(
        _edit(lambda d: d["fronts"]["paper_step"]["pid"]["evaluations"][1]["gains"].update(kp="x")),
        ("fronts.paper_step.pid.evaluations[1].gains.kp", "finite number"),
        id="gain-a-string",
    ),
    pytest.param(
        _edit(
            lambda d: d["fronts"]["paper_step"]["pid"].update(
                evaluations=[
                    {**e, "completed": False}
                    for e in d["fronts"]["paper_step"]["pid"]["evaluations"]
                ]
            )
        ),
        ("fronts.paper_step.pid.evaluations: no completed run",),
        id="no-completed-run",
    ),
    pytest.param(
        lambda: "[" * 200_000 + "]" * 200_000, ("its JSON nests too deep",), id="200k-deep"
    ),
    # what the claims cannot be judged on: a search that cannot be told, values no run gives
    pytest.param(
        _edit(lambda d: d.pop("meta") and None), ("meta: missing", "tuned_on"), id="no-meta"
    ),
    pytest.param(
        _edit(lambda d: d["meta"].pop("budget") and None), ("meta.budget: missing",), id="no-budget"
    ),
    pytest.param(
        _edit(lambda d: d["meta"].update(tuned_on="paper_circle")),
        ("meta.tuned_on: must be one of paper_step", 'a string ("paper_circle")'),
        id="tuned-on-unknown",
    ),
    pytest.param(
        _edit(lambda d: d["meta"].update(controllers=["pid"])),
        ("meta.controllers: does not list uk-arc, uk-arc-bl, smc, asmc",),
        id="meta-controllers-subset",
    ),
    pytest.param(
        _edit(lambda d: d["fronts"]["paper_sine"].update(zz=d["fronts"]["paper_sine"]["pid"])),
        ("fronts.paper_sine.zz: 'zz' is not in meta.controllers",),
        id="front-not-listed",
    ),
    pytest.param(
        _edit(lambda d: d["fronts"]["paper_step"]["smc"]["meta"].update(budget=10)),
        ("fronts.paper_step.smc.meta.budget", "not meta.budget 192"),
        id="budget-differs",
    ),
    pytest.param(
        _edit(
            lambda d: d["fronts"]["paper_step"]["pid"]["evaluations"][2].update(
                values=[0.1, -2.0, 30.0]
            )
        ),
        ("fronts.paper_step.pid.evaluations[2].values", "never negative"),
        id="values-negative",
    ),
]


@pytest.mark.parametrize(("make", "expected"), FRONTS_CASES)
def test_reproduce_refuses_a_bad_fronts_file_naming_the_key_before_its_first_job(
    make, expected, tmp_path, monkeypatch, capsys
):
    import json

    from cobot_uk.cli.reproduce_paper import main as reproduce_main
    from cobot_uk.experiments import campaign as engines

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(engines, "run_job", _no_job)
    doc = make()
    path = tmp_path / "fronts.json"
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    code = run_with(reproduce_main, ["--fronts", str(path), "--out", str(tmp_path / "out"),
                                     "--engine", "serial"])  # fmt: skip
    assert code == 2
    line = assert_one_error(capsys.readouterr().err, expected)
    assert line.startswith(f"error: --fronts {path}: "), line
    assert tree(tmp_path) == {"fronts.json"}  # no --out, no INCOMPLETE


def test_the_shipped_fronts_file_covers_the_claims_and_a_diverged_run_may_be_nan(tmp_path):
    import json
    import math

    from cobot_uk.paper.fronts import FRONTS_FILE, FrontSet
    from cobot_uk.paper.reproduce import PAPER_SCENARIOS

    FrontSet.load(FRONTS_FILE).check_covers(PAPER_SCENARIOS, FRONTS_FILE)
    doc = _shipped_fronts()
    doc["fronts"]["paper_step"]["pid"]["evaluations"][0].update(values=[float("nan")] * 3,
                                                                completed=False)  # fmt: skip
    path = tmp_path / "f.json"
    path.write_text(json.dumps(doc))  # NaN, as FrontSet.save wrote a diverged run before
    loaded = FrontSet.load(path)
    loaded.check_covers(PAPER_SCENARIOS, path)
    saved = loaded.save(tmp_path / "again.json")  # strict JSON now: the diverged run's null
    written = json.loads(saved.read_text(), parse_constant=lambda c: pytest.fail(f"{c} written"))
    assert written["fronts"]["paper_step"]["pid"]["evaluations"][0]["values"] == [None] * 3
    again = FrontSet.load(saved)
    again.check_covers(PAPER_SCENARIOS, saved)
    diverged = again.fronts["paper_step"]["pid"].evaluations[0]
    assert not diverged.completed and all(math.isnan(x) for x in diverged.values)


def run_with(entry, argv: list[str]) -> int:
    """``entry(argv)``'s exit status; argparse's errors (SystemExit) included."""
    try:
        return entry(argv)
    except SystemExit as exc:
        return exc.code


# ---- the library API ----------------------------------------------------------------------

BASE = {"robot": {"name": "joint_module"}, "task": {"duration_s": 0.2}}

MAPPING_CASES = [
    pytest.param(
        {"controllers": {"pid": {"kp": "10"}}}, ("controllers.pid", "kp", "'10'"), id="gain-string"
    ),
    pytest.param(
        {"controllers": {"ctc": {"kd": ["1", "2"]}}},
        ("controllers.ctc", "kd"),
        id="gain-string-list",
    ),
    pytest.param(
        {"controllers": {"uk-arc": {"kappa": "7"}}},
        ("controllers.uk-arc", "kappa"),
        id="kappa-string",
    ),
    pytest.param(
        {"controllers": {"pid": {"kp": True}}},
        ("controllers.pid", "kp"),
        id="gain-bool",
    ),
    pytest.param(
        {"controllers": {"pid": "kp=10"}}, ("controllers.pid", "table"), id="gains-a-string"
    ),
    pytest.param({"controllers": ["pid"]}, ("[controllers]",), id="controllers-a-list"),
    pytest.param({"name": {"a": 1}}, ("name must be a string",), id="name-table"),
    pytest.param({"name": ["a"]}, ("name must be a string",), id="name-list"),
    pytest.param({"description": 3}, ("description must be a string",), id="description-number"),
    pytest.param({"gains_note": {"x": 1}}, ("gains_note must be a string",), id="note-table"),
    pytest.param({"robot": {"name": {"a": 1}}}, ("robot.name",), id="robot-name-table"),
    pytest.param({"robot": "panda"}, ("[robot]", "table"), id="robot-a-string"),
    pytest.param(
        {"task": {"duration_s": 0.2005}},
        ("task.duration_s", "whole number"),
        id="duration-not-multiple",
    ),
    pytest.param(
        {"task": {"duration_s": 1e-4}},
        ("task.duration_s", "control period"),
        id="duration-below-dt",
    ),
    pytest.param({"task": {"period_s": 0.002}}, ("task.period_s", "2 dt"), id="period-2dt"),
    pytest.param({"plant": {"seed": 1.5}}, ("plant.seed",), id="seed-float"),
    pytest.param({"plant": {"seed": True}}, ("plant.seed",), id="seed-bool"),
    pytest.param(
        {"plant": {"seed": 2**70}}, ("plant.seed must be in [0, 2**63 - 1]",), id="seed-2**70"
    ),
    pytest.param(
        {"task": {"kind": "step", "duration_s": 0.2, "plane": "../../etc/passwd"}},
        ("task.plane applies to the task kind(s) circle, line, eight, plane, pose",),
        id="plane-on-step",
    ),
    pytest.param(
        {"task": {"kind": "sine", "duration_s": 0.2, "hold_last": False}},
        ("task.hold_last applies to the task kind(s) file, ee_file, not to 'sine'",),
        id="hold-last-default-on-sine",
    ),
    pytest.param(
        {"task": {"kind": "sine", "duration_s": 0.2, "posture_kp": 5.0}},
        ("task.posture_kp applies", "ee_file, not to 'sine'"),
        id="posture-on-sine",
    ),
    pytest.param(
        {"task": {"duration_s": 1e308}},
        ("task.duration_s = 1e+308 s", "more than any run can log"),
        id="duration-1e308",
    ),
    pytest.param(
        {"task": {"kind": "sine", "duration_s": 0.2, "period_s": []}},
        ("task.period_s must be a number or a list of one number per joint, got []",),
        id="period-an-empty-list",
    ),
    pytest.param(
        {"task": {"kind": "sine", "duration_s": 0.2, "amplitude_deg": []}},
        ("task.amplitude_deg must be a number or a list",),
        id="amplitude-an-empty-list",
    ),
    pytest.param({"plant": {"modules": {"R": "x"}}}, ("plant.modules.R",), id="modules-string"),
    pytest.param(
        {"plant": {"modules": {"bogus": 1}}}, ("plant.modules", "'bogus'"), id="modules-key"
    ),
    pytest.param(
        {"plant": ["payload_kg", 1]},
        ("plant",),
        id="plant-a-list",
    ),
    pytest.param(
        {"plant": "circle"},
        ("plant",),
        id="plant-a-string",
    ),
    pytest.param(
        {"robot": {"urdf": "arm.urdf", "fixed_joints": 1.5}},
        ("robot.fixed_joints",),
        id="urdf-fixed-joints-a-number",
    ),
    pytest.param(
        {"simulation": {"max_torque_ratio": -1}},
        ("simulation.max_torque_ratio",),
        id="torque-ratio-negative",
    ),
    pytest.param(
        {"simulation": {"torque_fault_s": "1"}},
        ("simulation.torque_fault_s",),
        id="torque-fault-string",
    ),
    pytest.param(
        {"simulation": {"max_joint_error_deg": 0}},
        ("simulation.max_joint_error_deg",),
        id="max-error-zero",
    ),
]


@pytest.mark.parametrize(("extra", "expected"), MAPPING_CASES)
def test_scenario_from_mapping_names_the_field(extra, expected):
    with pytest.raises(CobotUKError) as info:
        scenario_from_mapping({**BASE, **extra})
    for part in expected:
        assert part in str(info.value), (part, str(info.value))


def _scenario(**extra):
    return scenario_from_mapping({**BASE, **extra})


BUILD_CASES = [
    pytest.param({}, "pid", {"kp": "10"}, ("controllers.pid", "kp", "'10'"), id="gain-string"),
    pytest.param({}, "ctc", {"kd": ["1"]}, ("controllers.ctc", "kd"), id="gain-string-list"),
    pytest.param({}, "pid", {"kq": 1.0}, ("controllers.pid", "'kq'"), id="gain-unknown-key"),
    pytest.param({}, "pid", {"kp": float("nan")}, ("controllers.pid", "kp"), id="gain-nan"),
    pytest.param({}, "pid", {"kp": [1.0, 2.0]}, ("controllers.pid", "kp"), id="gain-length"),
    pytest.param({}, "uk-arc", {"kappa": "7"}, ("controllers.uk-arc", "kappa"), id="kappa-string"),
    pytest.param({}, "pid", {"kappa": 7.0}, ("controllers.pid", "kappa"), id="kappa-on-pid"),
    pytest.param({}, "pid", {"kp": True}, ("controllers.pid", "kp"), id="gain-bool"),
    pytest.param({}, "pdi", None, ("controller", "'pdi'"), id="unknown-controller"),
    pytest.param({"robot": {"name": "kuka"}}, "pid", None, ("robot", "'kuka'"), id="unknown-robot"),
    pytest.param(
        {"robot": {"name": "joint_module", "options": {"foo": 1}}},
        "pid",
        None,
        ("robot.options", "'foo'"),
        id="options-unknown-key",
    ),
    pytest.param(
        {"robot": {"name": "panda", "options": {"modules": "large"}}},
        "pid",
        None,
        ("robot.options.modules",),
        id="options-modules-a-string",
    ),
    pytest.param(
        {"robot": {"name": "panda", "options": {"modules_file": 3}}},
        "pid",
        None,
        ("modules_file",),
        id="options-modules-file-number",
    ),
    pytest.param(
        {"robot": {"name": "panda", "options": {"modules": False}}},
        "pid",
        None,
        ("robot.options.modules",),
        id="options-modules-a-bool",
    ),
    pytest.param(
        {"robot": {"name": "joint_module", "home": [0.0, 0.0]}},
        "pid",
        None,
        ("robot.home",),
        id="home-length",
    ),
    pytest.param(
        {"robot": {"name": "joint_module", "rated_payload_kg": 1e7}, "plant": {"payload_kg": 1e6}},
        "pid",
        None,
        ("plant.payload_kg", "joint1"),
        id="payload-1e6",
    ),
    pytest.param(
        {"plant": {"modules": {"R": [1.0, 2.0]}}},
        "pid",
        None,
        ("plant.modules.R", "joint1"),
        id="modules-length",
    ),
    pytest.param(
        {"plant": {"modules": {"R": -1.0}}},
        "pid",
        None,
        ("plant.modules", "R", "'joint1'"),
        id="modules-negative",
    ),
    pytest.param(
        {"task": {"duration_s": 0.2, "amplitude_deg": [1.0, 2.0]}},
        "pid",
        None,
        ("task.amplitude_deg",),
        id="amplitude-length",
    ),
]


@pytest.mark.parametrize(("extra", "controller", "gains", "expected"), BUILD_CASES)
def test_build_simulation_names_the_field(extra, controller, gains, expected):
    scenario = _scenario(**extra)
    with pytest.raises(CobotUKError) as info:
        build_simulation(scenario, controller, gains=gains)
    for part in expected:
        assert part in str(info.value), (part, str(info.value))


def test_a_long_duration_is_refused_before_its_log_is_allocated():
    sim = build_simulation(_scenario(), "pid")
    with pytest.raises(CobotUKError, match="GB"):
        sim.check_memory(1e5)
    with pytest.raises(CobotUKError, match="GB"):
        sim.run(1e5)  # refused at once, nothing allocated
    with pytest.raises(CobotUKError, match="whole number of control periods"):
        sim.run(0.2005)


def test_every_task_key_applies_to_some_kinds_and_the_shipped_scenarios_keep_to_them():
    from cobot_uk.data import scenarios_dir
    from cobot_uk.scenario import load_scenario
    from cobot_uk.scenario.schema import TASK_KEY_KINDS, TASK_KINDS, TaskSpec

    keys = {f.name for f in fields(TaskSpec)}
    assert set(TASK_KEY_KINDS) <= keys
    assert keys - set(TASK_KEY_KINDS) == {"kind", "duration_s", "initial_offset_deg"}
    assert all(set(kinds) <= set(TASK_KINDS) for kinds in TASK_KEY_KINDS.values())
    tasks = {p: tomllib.loads(p.read_text()).get("task") for p in scenarios_dir().rglob("*.toml")}
    tasks = {p: t for p, t in tasks.items() if t is not None}
    assert len(tasks) > 20
    for path, task in tasks.items():  # none gives a key its kind does not take
        kind = task.get("kind", "sine")
        assert all(kind in TASK_KEY_KINDS.get(key, TASK_KINDS) for key in task), path
    load_scenario(scenarios_dir() / "panda_pose.toml")  # and a shipped one still loads


def test_nominal_payload_range_is_what_the_joints_hold():
    from cobot_uk.errors import InvalidParameterError

    base = {**BASE, "robot": {"name": "joint_module", "rated_payload_kg": 1e308}}
    with pytest.raises(InvalidParameterError) as info:
        build_simulation(scenario_from_mapping({**base, "nominal": {"payload_kg": 1e308}}), "pid")
    most = float(str(info.value).split("at most ")[1].split(" kg")[0])
    assert 1.0 < most < 1e3
    sim = build_simulation(scenario_from_mapping({**base, "nominal": {"payload_kg": 0.98 * most}}),
                           "pid")  # fmt: skip
    held = sim.model.gravity(sim.q0)
    assert abs(held[0]) <= sim.controller.context.torque_limit[0]
    with pytest.raises(InvalidParameterError, match=r"nominal\.payload_kg = "):
        build_simulation(
            scenario_from_mapping({**base, "nominal": {"payload_kg": 1.02 * most}}), "pid"
        )


def test_scenario_dataclass_refuses_a_name_given_as_a_table():
    with pytest.raises(CobotUKError, match="name must be a string"):
        Scenario(name={"a": 1})


def test_the_table_has_a_case_for_every_class_of_the_issue():
    ids = {c.id for c in CASES}
    for needed in ("duplicated-controller", "scenario-empty", "out-empty", "amplitude-on-step",
                   "period-below-two-dt", "payload-1e6-joint-module", "duration-1e5",
                   "scenario-no-robot", "scenario-no-task", "duration-not-multiple-of-dt",
                   "scenario-name-table", "out-is-a-file", "out-readonly-parent",
                   "scenario-is-a-folder", "scenario-binary", "scenario-latin1",
                   "duration-below-dt", "scenario-robot-options-unknown-key",
                   "scenario-unknown-robot", "modules-bad-key", "modules-wrong-length",
                   "modules-negative", "modules-file-missing-table", "duration-1e6-circle",
                   "duration-1e308", "plane-on-a-step-task", "nominal-payload-1e308"):  # fmt: skip
        assert needed in ids


def test_plant_substeps_are_bounded_where_the_schema_reads_them():
    """2**70 MuJoCo steps a control period never end (the run hung): refused at once."""
    from cobot_uk.scenario.schema import MAX_PLANT_SUBSTEPS, SimulationSpec

    assert SimulationSpec(plant_substeps=MAX_PLANT_SUBSTEPS).plant_substeps == 1000
    for bad in (MAX_PLANT_SUBSTEPS + 1, 2**70):
        with pytest.raises(InvalidParameterError, match="plant_substeps must be at most 1000"):
            SimulationSpec(plant_substeps=bad)
