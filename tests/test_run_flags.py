"""run_arm.py's interface: one flag name in every command, scenario keys set from the command
line, recorded runs no longer than their file, logs with units, quaternion orders."""

from __future__ import annotations

import csv
import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from cobot_uk.cli.run_arm import main
from cobot_uk.errors import ScenarioError
from tests.conftest import run_cli

ROOT = Path(__file__).resolve().parents[1]
JM = ["--robot", "joint_module", "--no-plots", "--no-animation"]


def _run(argv, tmp_path, capsys):
    """(exit status, the error lines, the names made under tmp_path)."""
    code, lines, _, made = run_cli(main, argv, tmp_path, capsys)
    return code, lines, made


def _metrics(out: Path) -> dict:
    return json.loads((out / "metrics.json").read_text())


def _scenario(out: Path) -> dict:
    return json.loads((out / "scenario.json").read_text())


# ---------------------------------------------------------------- --controller / --controllers
def test_controllers_is_another_spelling_of_controller(tmp_path, capsys):
    out = tmp_path / "out"
    argv = [*JM, "--controllers", "pid,ctc", "--duration", "0.05", "--out", str(out)]
    assert main(argv) == 0
    assert list(_metrics(out)["controllers"]) == ["pid", "ctc"]
    capsys.readouterr()


def test_controller_and_controllers_together_are_refused(tmp_path, capsys):
    argv = [*JM, "--controller", "pid", "--controllers", "ctc", "--out", str(tmp_path / "o")]
    code, lines, made = _run(argv, tmp_path, capsys)
    assert code == 2 and not made and len(lines) == 1
    assert "--controller and --controllers are one flag" in lines[0]


def test_an_empty_controllers_list_names_the_flag_given(tmp_path, capsys):
    code, lines, _ = _run([*JM, "--controllers", ",", "--out", str(tmp_path / "o")], tmp_path,
                          capsys)  # fmt: skip
    assert code == 2 and "--controllers needs at least one controller name" in lines[0]


def test_the_help_documents_controller_only(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert "--controller " in out and "--controllers" not in out


# ---------------------------------------------------------------- --set KEY=VALUE
def _resolve(argv):
    """The scenario the flags ask for and the controllers it runs (nothing is built or run)."""
    from cobot_uk.cli.run_arm import build_parser
    from cobot_uk.cli.run_scenario import controller_names, resolve

    args = build_parser().parse_args(argv)
    resolved = resolve(args)
    return resolved.scenario, controller_names(args, resolved.scenario, resolved.controllers)


def test_set_values_are_typed_by_the_schema_and_reach_scenario_json(tmp_path, capsys):
    out = tmp_path / "out"
    argv = [*JM, "--controller", "pid", "--duration", "0.05", "--set", "plant.payload_kg=0.75",
            "--set", "controllers.pid.kp=300", "--set", "plant.friction=coulomb_viscous",
            "--set", "plant.ideal_sensors=true", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    capsys.readouterr()
    scenario = _scenario(out)
    assert scenario["plant"]["payload_kg"] == 0.75
    assert scenario["plant"]["friction"] == "coulomb_viscous"  # a bare word: a string
    assert scenario["plant"]["ideal_sensors"] is True
    assert scenario["controllers"]["pid"]["kp"] == 300
    assert _metrics(out)["controllers"]["pid"]["gains"]["kp"] == 300  # the gain the run used


@pytest.mark.parametrize(
    ("sets", "expected"),
    [
        (["plant.payload_kg=-1"], "--set plant.payload_kg: plant.payload_kg must be >= 0"),
        (["plant.payload_kg=heavy"], "--set plant.payload_kg: plant.payload_kg must be a real"),
        (["plant.paylod_kg=1"], "--set plant.paylod_kg: unknown key(s) 'paylod_kg' in [plant]; "
         "allowed: disturbance, encoder_quantisation, friction"),
        (["plnt.payload_kg=1"], "--set plnt.payload_kg: unknown key(s) 'plnt' in "),
        (["controllers.pid.kp=-1"], "--set controllers.pid.kp: controllers.pid: kp must be >= 0"),
        (["controllers.pid.kpp=1"], "--set controllers.pid.kpp: unknown key(s) 'kpp' in "
         "controllers.pid; allowed: bandwidth"),
        (["task.kind.x=1"], "--set task.kind.x: task.kind is a value ('sine'), not a table"),
        (["task.duration_s=0.0015"], "--set task.duration_s: task.duration_s = 0.0015 s is not a "
         "whole number of control periods"),
        (["plant.seed=1", "plant.seed=2"], "--set plant.seed is given more than once"),
        # found while building (the drive cannot hold it), not by the schema: named all the same
        # (rated for 1 kg: the rating raised so that the holding check is the one that speaks)
        (["robot.rated_payload_kg=1e7", "plant.payload_kg=50"],
         "--set plant.payload_kg: plant.payload_kg = 50 kg: holding"),
    ],
)  # fmt: skip
def test_a_bad_set_is_exit_2_with_the_schemas_message_naming_the_key(sets, expected, tmp_path,
                                                                      capsys):  # fmt: skip
    argv = [*JM, "--controller", "pid", "--out", str(tmp_path / "o")]
    for s in sets:
        argv += ["--set", s]
    code, lines, made = _run(argv, tmp_path, capsys)
    assert code == 2 and not made and len(lines) == 1, lines
    assert expected in lines[0], lines[0]


@pytest.mark.parametrize(
    ("text", "expected"),
    [("payload", "expected KEY=VALUE"), ("=1", "'' is not a key"),
     ("plant..payload_kg=1", "'plant..payload_kg' is not a key")],
)  # fmt: skip
def test_a_set_that_is_not_key_value_is_an_argument_error(text, expected, capsys):
    with pytest.raises(SystemExit) as info:
        main([*JM, "--set", text])
    assert info.value.code == 2
    assert expected in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--payload", "1", "--set", "plant.payload_kg=2"],
         "--payload and --set plant.payload_kg both set plant.payload_kg; give one of them"),
        (["--duration", "1", "--set", "task={ duration_s = 2 }"],
         "--duration and --set task both set task.duration_s"),
        (["--seed", "1", "--set", "plant.seed=2"], "--seed and --set plant.seed both set"),
        (["--task", "step", "--set", "task.kind=sine"], "--task and --set task.kind both set"),
        (["--fixed-joints", "none", "--set", "robot.fixed_joints=[]"],
         "--fixed-joints and --set robot.fixed_joints both set robot.fixed_joints"),
    ],
)  # fmt: skip
def test_a_flag_and_a_set_of_the_same_key_are_refused(argv, expected, tmp_path, capsys):
    code, lines, made = _run([*JM, *argv, "--out", str(tmp_path / "o")], tmp_path, capsys)
    assert code == 2 and not made and expected in lines[0], lines


def test_set_works_on_a_scenario_file(tmp_path):
    text = (ROOT / "scenarios" / "joint_module_sine.toml").read_text()
    (tmp_path / "s.toml").write_text(text)
    sets = ["--set", "task.period_s=[3]", "--set", "robot.options.module=large"]
    scenario, names = _resolve(["--scenario", str(tmp_path / "s.toml"), *sets])
    assert scenario.task.period_s == (3.0,) and scenario.robot.options == {"module": "large"}
    assert names == list(scenario.controllers)  # the file's own tables


def test_a_path_set_is_the_current_folders_and_the_files_own_is_the_files(tmp_path, monkeypatch):
    from tests.test_recorded import logged, write_csv

    monkeypatch.chdir(tmp_path)
    (tmp_path / "elsewhere").mkdir()
    write_csv(tmp_path / "elsewhere" / "log.csv", *logged(duration=1.0)[:2])
    write_csv(tmp_path / "here.csv", *logged(duration=2.0)[:2])
    (tmp_path / "elsewhere" / "s.toml").write_text(
        '[robot]\nname = "panda"\n[task]\nkind = "file"\nreference = "log.csv"\n'
    )
    own, _ = _resolve(["--scenario", "elsewhere/s.toml"])
    assert own.task.reference == str(tmp_path / "elsewhere" / "log.csv")
    assert own.task.duration_s == pytest.approx(1.0, abs=0.01)
    scenario, _ = _resolve(["--scenario", "elsewhere/s.toml", "--set", "task.reference=here.csv"])
    assert scenario.task.reference == "here.csv"
    assert scenario.task.duration_s == pytest.approx(2.0, abs=0.01)  # its span


def test_set_works_on_a_urdf_arm(tmp_path):
    from tests.conftest import three_link_urdf

    (tmp_path / "arm.urdf").write_text(three_link_urdf())
    scenario, _ = _resolve(["--robot", str(tmp_path / "arm.urdf"), "--set", "robot.home=[0, 0.5, "
                            "0.5]", "--set", "plant.payload_kg=0.2"])  # fmt: skip
    assert scenario.robot.home == (0.0, 0.5, 0.5) and scenario.plant.payload_kg == 0.2
    assert scenario.robot.urdf == str(tmp_path / "arm.urdf")


@pytest.mark.parametrize(
    "sets",
    [["--set", "robot.urdf=arm.urdf"], ["--set", 'robot={ urdf = "arm.urdf" }'],
     ["--scenario", "jm.toml", "--set", "robot.urdf=arm.urdf"]],
    ids=["shipped-panda", "robot-table", "scenario-file"],
)  # fmt: skip
def test_a_urdf_set_on_a_registered_robots_scenario_is_refused(sets, tmp_path, monkeypatch,
                                                               capsys):  # fmt: skip
    """Not an arm of one's own run as 'panda' with the Panda's gains and task."""
    from tests.conftest import three_link_urdf

    monkeypatch.chdir(tmp_path)
    (tmp_path / "arm.urdf").write_text(three_link_urdf())
    (tmp_path / "jm.toml").write_text('[robot]\nname = "joint_module"\n[task]\nkind = "sine"\n')
    code, lines, made = _run([*sets, "--out", "o"], tmp_path, capsys)
    assert code == 2 and not made
    name = "joint_module" if "jm.toml" in sets else "panda"
    assert f"is the scenario of the registered robot {name!r}" in lines[0], lines
    assert lines[0].startswith("error: --set robot") and "--robot PATH.urdf" in lines[0]


def test_a_urdf_set_on_a_urdf_arms_scenario_replaces_its_arm(tmp_path, monkeypatch):
    from tests.conftest import three_link_urdf

    monkeypatch.chdir(tmp_path)
    (tmp_path / "arm.urdf").write_text(three_link_urdf())
    scenario, _ = _resolve(["--scenario", str(ROOT / "scenarios" / "xarm7_sine.toml"), "--set",
                            "robot.urdf=arm.urdf", "--set", "robot.modules=auto",
                            "--set", "robot.home=[0, 0, 0]"])  # fmt: skip
    assert scenario.robot.urdf == "arm.urdf" and scenario.robot.name == "arm"


def test_a_gain_set_adds_its_controller_and_keeps_the_others(tmp_path):
    text = '[robot]\nname = "joint_module"\n[task]\nkind = "sine"\n'
    (tmp_path / "bare.toml").write_text(text)  # no [controllers.NAME] table: the six defaults
    _, names = _resolve(["--scenario", str(tmp_path / "bare.toml"), "--set",
                         "controllers.pid.kp=300"])  # fmt: skip
    assert names == ["uk-arc", "uk-arc-bl", "pid", "smc", "asmc", "ctc"]
    _, names = _resolve(["--scenario", str(tmp_path / "bare.toml"), "--set",
                         "controllers.osc.kp=300"])  # fmt: skip
    assert names == ["uk-arc", "uk-arc-bl", "pid", "smc", "asmc", "ctc", "osc"]
    (tmp_path / "two.toml").write_text(text + "[controllers.uk-arc]\n[controllers.ctc]\n")
    scenario, names = _resolve(["--scenario", str(tmp_path / "two.toml"), "--set",
                                "controllers.pid.kp=300"])  # fmt: skip
    assert names == ["uk-arc", "ctc", "pid"] and scenario.controllers["pid"] == {"kp": 300}


def test_a_gain_set_for_a_controller_that_is_not_run_is_refused(tmp_path, capsys):
    argv = [*JM, "--controller", "ctc", "--set", "controllers.pid.kp=300", "--out",
            str(tmp_path / "o")]  # fmt: skip
    code, lines, made = _run(argv, tmp_path, capsys)
    assert code == 2 and not made
    assert "--set controllers.pid.kp sets the gains of pid, which --controller does not run" in (
        lines[0])  # fmt: skip


def test_a_quoted_key_sets_the_gains_of_a_controller_named_by_import_path():
    own = "cobot_uk.controllers.pid:PIDController"
    _, names = _resolve([*JM, "--controller", own, "--set", f'controllers."{own}".kp=12'])
    assert names == [own]
    scenario, _ = _resolve([*JM, "--controller", own, "--set", f'controllers."{own}".kp=12'])
    assert scenario.controllers[own] == {"kp": 12}


# ---------------------------------------------------------------- --task custom --constraint
def test_task_custom_takes_its_constraint_from_the_command_line(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "examples"))
    scenario, names = _resolve(["--task", "custom", "--constraint", "custom_constraint:height",
                                "--set", "task.constraint_options.amplitude_m=0.03"])  # fmt: skip
    assert scenario.task.kind == "custom" and scenario.task.constraint == "custom_constraint:height"
    assert scenario.task.constraint_options == {"amplitude_m": 0.03}
    assert names == ["uk-arc", "uk-arc-bl", "osc"]  # the circle's controllers that run task rows
    assert scenario.plant.payload_kg == 1.0 and scenario.name == "panda_custom"
    # an arm without end-effector tasks: its sine scenario's plant and task-space controllers
    scenario, names = _resolve(["--robot", "joint_module", "--task", "custom", "--constraint",
                                "custom_constraint:height"])  # fmt: skip
    assert scenario.name == "joint_module_custom" and names == ["uk-arc", "uk-arc-bl"]


@pytest.mark.slow
def test_task_custom_with_a_constraint_runs(tmp_path, capsys, monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "examples"))
    out = tmp_path / "out"
    argv = ["--task", "custom", "--constraint", "custom_constraint:height", "--controller",
            "uk-arc", "--duration", "0.2", *JM[2:], "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    capsys.readouterr()
    assert _metrics(out)["controllers"]["uk-arc"]["completed"]
    assert _scenario(out)["task"]["constraint"] == "custom_constraint:height"


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--task", "custom"], "--task custom needs --constraint package.module:factory"),
        (["--constraint", "m:f"], "--constraint goes with --task custom"),
        (["--scenario", str(ROOT / "scenarios" / "joint_module_sine.toml"), "--constraint",
          "m:f"], "--constraint applies to a custom task (task.kind = 'custom'), not to 'sine'"),
        (["--task", "custom", "--constraint", "nomodule:f", "--controller", "uk-arc"],
         "task.constraint 'nomodule:f': cannot import module 'nomodule'"),
    ],
)  # fmt: skip
def test_bad_constraint_flags_exit_2(argv, expected, tmp_path, capsys):
    code, lines, made = _run([*argv, "--out", str(tmp_path / "o")], tmp_path, capsys)
    assert code == 2 and not made and expected in lines[0], lines


def test_a_constraint_that_is_not_an_import_path_is_an_argument_error(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--task", "custom", "--constraint", "height"])
    assert info.value.code == 2
    assert "--constraint must be an import path package.module:factory" in capsys.readouterr().err


# ---------------------------------------------------------------- a run longer than its file
def _log(path: Path) -> dict[str, np.ndarray]:
    """A run's CSV log, column name -> values."""
    rows = list(csv.reader(path.read_text().splitlines()))
    data = np.array(rows[1:], dtype=float)
    return {name: data[:, j] for j, name in enumerate(rows[0])}


def _joint_file(path: Path, duration: float) -> Path:
    from tests.test_recorded import logged, write_csv

    return write_csv(path, *logged(duration=duration)[:2])


def _ee_file(path: Path, duration: float) -> Path:
    """A path of the Panda's flange pointing down: 2 cm along x, at rest at both ends."""
    k = np.arange(round(duration / 0.01) + 1)
    s = (1 - np.cos(np.pi * k / k[-1])) / 2
    rows = [f"{0.01 * i:.3f},{0.3069 + 0.02 * si:.6f},0,0.4868,0,1,0,0"
            for i, si in zip(k, s, strict=True)]  # fmt: skip
    path.write_text("\n".join(["time,x,y,z,qw,qx,qy,qz", *rows]) + "\n")
    return path


@pytest.mark.parametrize("kind", ["file", "ee_file"])
def test_a_recorded_run_longer_than_its_file_is_refused_with_the_files_span(kind, tmp_path,
                                                                            capsys):  # fmt: skip
    make = _joint_file if kind == "file" else _ee_file
    path = make(tmp_path / "ref.csv", 1.0)
    argv = ["--task", kind, "--reference", str(path), "--controller", "pid", "--duration", "20",
            "--out", str(tmp_path / "o")]  # fmt: skip
    code, lines, made = _run(argv, tmp_path, capsys)
    assert code == 2 and made == set() and len(lines) == 1, lines
    for part in ("task.duration_s = 20 s is longer than the recorded reference",
                 f"{path} spans 1 s", "--hold-last", "task.hold_last = true"):  # fmt: skip
        assert part in lines[0], (part, lines[0])
    scenario, _ = _resolve([*argv, "--hold-last"])  # accepted when asked to hold
    assert scenario.task.hold_last and scenario.task.duration_s == 20.0


def test_the_span_refused_is_the_played_one_after_the_time_scale(tmp_path, capsys):
    path = _joint_file(tmp_path / "ref.csv", 1.0)
    argv = ["--task", "file", "--reference", str(path), "--time-scale", "2"]
    scenario, _ = _resolve([*argv, "--duration", "1.8"])  # within the 2 s played
    assert scenario.task.duration_s == 1.8
    code, lines, _ = _run([*argv, "--duration", "2.5", "--out", str(tmp_path / "o")], tmp_path,
                          capsys)  # fmt: skip
    assert code == 2 and "spans 2 s played at task.time_scale 2" in lines[0], lines


def test_a_scenario_files_duration_beyond_its_file_is_refused_unless_it_holds(tmp_path, capsys):
    _joint_file(tmp_path / "log.csv", 1.0)
    text = '[robot]\nname = "panda"\n[task]\nkind = "file"\nreference = "log.csv"\n'
    (tmp_path / "s.toml").write_text(text + "duration_s = 3.0\n")
    code, lines, made = _run(["--scenario", str(tmp_path / "s.toml"), "--out",
                              str(tmp_path / "o")], tmp_path, capsys)  # fmt: skip
    assert code == 2 and not made
    assert lines[0].startswith(f"error: {tmp_path / 's.toml'}: task.duration_s = 3 s is longer")
    for argv in (["--hold-last"], ["--set", "task.hold_last=true"]):
        scenario, _ = _resolve(["--scenario", str(tmp_path / "s.toml"), *argv])
        assert scenario.task.duration_s == 3.0 and scenario.task.hold_last
    (tmp_path / "h.toml").write_text(text + "duration_s = 3.0\nhold_last = true\n")
    assert _resolve(["--scenario", str(tmp_path / "h.toml")])[0].task.hold_last


@pytest.mark.parametrize(
    ("argv", "expected"),
    [(["--task", "sine", "--hold-last"],
      "--hold-last applies to recorded tasks (--task file or ee_file), not to 'sine'"),
     (["--task", "sine", "--set", "task.hold_last=true"],
      "--set task.hold_last: task.hold_last applies to recorded tasks (file, ee_file), not 'sine'"),
     (["--task", "file", "--reference", "ref.csv", "--set", "task.hold_last=1"],
      "--set task.hold_last: task.hold_last must be true or false, got 1")],
)  # fmt: skip
def test_hold_last_on_a_task_without_a_file_is_refused(argv, expected, tmp_path, capsys,
                                                       monkeypatch):  # fmt: skip
    monkeypatch.chdir(tmp_path)
    _joint_file(tmp_path / "ref.csv", 1.0)
    code, lines, made = _run([*argv, "--out", "o"], tmp_path, capsys)
    assert code == 2 and not made and expected in lines[0], lines


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["file", "ee_file"])
def test_hold_last_holds_the_last_sample_at_rest_after_the_files_end(kind, tmp_path, capsys):
    make = _joint_file if kind == "file" else _ee_file
    path = make(tmp_path / "ref.csv", 0.4)
    out = tmp_path / "out"
    argv = ["--task", kind, "--reference", str(path), "--controller", "pid", "--duration", "0.6",
            "--hold-last", *JM[2:], "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    capsys.readouterr()
    assert _metrics(out)["duration_s"] == pytest.approx(0.6)
    log = _log(out / "logs" / "pid.csv")
    t = log["time[s]"]
    after = t > 0.4 + 1e-9
    assert after.sum() >= 190
    for name in [c for c in log if c.startswith("q_ref[")]:
        speed = log[name.replace("q_ref", "qdot_ref").replace("[rad]", "[rad/s]")]
        if kind == "file":  # the joint reference stands still at the last sample
            np.testing.assert_allclose(log[name][after], log[name][after][0], atol=1e-12)
            np.testing.assert_allclose(speed[after], 0.0, atol=1e-12)
        else:  # the path's inverse kinematics settles onto its last sample
            assert abs(speed[-1]) < 1e-5 and abs(speed[-1]) <= abs(speed[after][0]) + 1e-12
    if kind == "ee_file":  # the path stands still at its fit's end, by the last sample
        ref = log["ee_ref[x][m]"]
        np.testing.assert_allclose(ref[after], ref[after][0], atol=1e-15)
        assert ref[after][0] == pytest.approx(0.3269, abs=5e-5)  # x of the last sample


# ---------------------------------------------------------------- logs: units, Parquet
def test_the_logs_header_names_every_columns_unit(tmp_path, capsys):
    out = tmp_path / "out"
    assert main([*JM, "--controller", "asmc", "--duration", "0.05", "--out", str(out)]) == 0
    capsys.readouterr()
    header = (out / "logs" / "asmc.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "time[s]"
    assert {"q[joint1][rad]", "qdot_ref[joint1][rad/s]", "tau_cmd[joint1][N m]",
            "current_ref[joint1][A]", "voltage[joint1][V]", "friction[joint1][N m]",
            "s[0][rad/s]", "K[0][rad/s^2]"} <= set(header)  # fmt: skip
    assert all(h.endswith("]") and h.count("[") == h.count("]") for h in header)


def test_log_format_parquet_writes_the_same_table(tmp_path, capsys):
    pq = pytest.importorskip("pyarrow.parquet")
    runs = {}
    for fmt in ("csv", "parquet"):
        out = tmp_path / fmt
        assert main([*JM, "--controller", "pid", "--duration", "0.05", "--log-format", fmt,
                     "--out", str(out)]) == 0  # fmt: skip
        assert [p.name for p in (out / "logs").iterdir()] == [f"pid.{fmt}"]
        runs[fmt] = out / "logs" / f"pid.{fmt}"
    capsys.readouterr()
    table, log = pq.read_table(runs["parquet"]), _log(runs["csv"])
    assert table.column_names == list(log)
    for name, values in log.items():
        np.testing.assert_allclose(table.column(name).to_numpy(), values, rtol=1e-15)


def test_log_format_parquet_without_pyarrow_is_exit_2_before_any_output(tmp_path, capsys,
                                                                         monkeypatch):  # fmt: skip
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    argv = [*JM, "--controller", "pid", "--log-format", "parquet", "--out", str(tmp_path / "o")]
    code, lines, made = _run(argv, tmp_path, capsys)
    assert code == 2 and not made and len(lines) == 1
    for part in ("--log-format parquet", "needs pyarrow", "pip install pyarrow",
                 "cobot_uk[parquet]", "--log-format csv"):  # fmt: skip
        assert part in lines[0], lines[0]


def test_log_format_is_csv_or_parquet(capsys):
    with pytest.raises(SystemExit) as info:
        main([*JM, "--log-format", "xlsx"])
    assert info.value.code == 2 and "invalid choice: 'xlsx'" in capsys.readouterr().err


# ---------------------------------------------------------------- quaternion orders
def _pose_path(n: int = 61):
    """Times, positions and quaternions (x, y, z, w, as scipy gives them) of the flange
    pointing down, turning 20 deg about the vertical while moving 2 cm along x."""
    from scipy.spatial.transform import Rotation

    t = np.linspace(0.0, 0.6, n)
    s = (1 - np.cos(np.pi * t / t[-1])) / 2
    p = np.column_stack([0.3069 + 0.02 * s, np.zeros(n), np.full(n, 0.4868)])
    turn = Rotation.from_euler("z", np.deg2rad(20.0) * s[:, None])
    xyzw = (turn * Rotation.from_quat([1.0, 0.0, 0.0, 0.0])).as_quat()
    return t, p, xyzw


def _write(path: Path, header: list[str], *blocks) -> Path:
    data = np.column_stack(blocks)
    path.write_text("\n".join([",".join(header), *(",".join(f"{x:.12g}" for x in r)
                                                   for r in data)]) + "\n")  # fmt: skip
    return path


def _orientation(path: Path, order: str = "wxyz"):
    from cobot_uk.scenario.recorded import ee_reference
    from cobot_uk.scenario.schema import TaskSpec

    position, orientation = ee_reference(TaskSpec(kind="ee_file", reference=str(path),
                                                  quat_order=order))  # fmt: skip
    times = np.linspace(0.0, 0.6, 13)
    return (np.array([position.evaluate(t).q for t in times]),
            np.array([orientation.evaluate(t).R for t in times]),
            np.array([orientation.evaluate(t).omega for t in times]))  # fmt: skip


def test_the_same_path_written_in_either_order_gives_the_same_reference(tmp_path):
    t, p, xyzw = _pose_path()
    wxyz = xyzw[:, [3, 0, 1, 2]]
    xyz = ["time", "x", "y", "z"]
    files = {
        ("named.csv", "wxyz"): _write(tmp_path / "named.csv", [*xyz, "qw", "qx", "qy", "qz"], t,
                                      p, wxyz),
        # named columns say which is which, whatever their order in the file
        ("named_last.csv", "wxyz"): _write(tmp_path / "named_last.csv",
                                           [*xyz, "qx", "qy", "qz", "qw"], t, p, xyzw),
        ("wxyz.csv", "wxyz"): _write(tmp_path / "wxyz.csv", [*xyz, "q0", "q1", "q2", "q3"], t, p,
                                     wxyz),
        ("xyzw.csv", "xyzw"): _write(tmp_path / "xyzw.csv", [*xyz, "q0", "q1", "q2", "q3"], t, p,
                                     xyzw),
    }  # fmt: skip
    np.savez(tmp_path / "scipy.npz", time=t, position=p, quat=xyzw)  # as scipy gives them
    files["scipy.npz", "xyzw"] = tmp_path / "scipy.npz"
    want = _orientation(files["named.csv", "wxyz"])
    turned = np.degrees(np.arccos((np.trace(want[1][-1] @ want[1][0].T) - 1) / 2))
    assert turned == pytest.approx(20.0, abs=0.1)  # the path does turn
    for (name, order), path in files.items():
        got = _orientation(path, order)
        for a, b in zip(got, want, strict=True):
            np.testing.assert_allclose(a, b, atol=1e-12, err_msg=name)
    wrong = _orientation(files["xyzw.csv", "xyzw"], "wxyz")  # x, y, z, w read as w, x, y, z
    assert np.abs(wrong[1] - want[1]).max() > 0.5


def test_quat_order_reaches_the_scenario_and_is_refused_without_a_quaternion(tmp_path, capsys):
    t, p, xyzw = _pose_path()
    path = _write(tmp_path / "tcp.csv", ["time", "x", "y", "z", "q0", "q1", "q2", "q3"], t, p,
                  xyzw)  # fmt: skip
    scenario, _ = _resolve(["--task", "ee_file", "--reference", str(path), "--quat-order",
                            "xyzw"])  # fmt: skip
    assert scenario.task.quat_order == "xyzw" and scenario.to_dict()["task"]["quat_order"] == "xyzw"
    scenario, _ = _resolve(["--task", "ee_file", "--reference", str(path), "--set",
                            "task.quat_order=xyzw"])  # fmt: skip
    assert scenario.task.quat_order == "xyzw"
    joint = _joint_file(tmp_path / "joints.csv", 1.0)
    for argv, expected in (
        (["--task", "file", "--reference", str(joint), "--quat-order", "xyzw"],
         "--quat-order applies to an end-effector file (--task ee_file), not to 'file'; a joint "
         "file has no quaternion"),
        (["--task", "circle", "--quat-order", "wxyz"], "--quat-order applies to an end-effector"),
        (["--task", "ee_file", "--reference", str(path), "--set", "task.quat_order=zyxw"],
         "--set task.quat_order: task.quat_order must be 'wxyz' or 'xyzw'"),
        (["--task", "circle", "--set", "task.quat_order=xyzw"],
         "--set task.quat_order: task.quat_order applies to an end-effector file (ee_file)"),
    ):  # fmt: skip
        code, lines, made = _run([*argv, "--out", str(tmp_path / "o")], tmp_path, capsys)
        assert code == 2 and not made and expected in lines[0], lines
    with pytest.raises(SystemExit):
        main(["--task", "ee_file", "--quat-order", "wxzy"])
    assert "--quat-order must be wxyz or xyzw" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("header", "order", "quat", "expected"),
    [
        (["q0", "q1", "q2", "q3"], "xyzw", "0,0,0,2", ("column 'q3'", "norm is 2",
                                                       "q0, q1, q2, q3 read as x, y, z, w")),
        (["qw", "qx", "qy", "qz"], "wxyz", "2,0,0,0", ("column 'qw'", "qw, qx, qy, qz must be")),
        (["q0", "q1", "q2"], "xyzw", "0,1,0", ("column 'q3'", "q0, q1, q2, q3 (in the order x, "
                                               "y, z, w) are given for every component")),
        (["qw", "qx", "qy", "qz", "q0", "q1", "q2", "q3"], "wxyz", "1,0,0,0,1,0,0,0",
         ("the quaternion is given twice",)),
    ],
)  # fmt: skip
def test_a_bad_quaternion_message_states_the_order(header, order, quat, expected, tmp_path):
    from cobot_uk.trajectories.reference_file import ReferenceFileError, read_table
    from cobot_uk.trajectories.samples import pose_samples

    path = tmp_path / "tcp.csv"
    rows = [f"{0.01 * k:.2f},0.3,0,0.5,{quat}" for k in range(10)]
    path.write_text("\n".join([",".join(["time", "x", "y", "z", *header]), *rows]) + "\n")
    with pytest.raises(ReferenceFileError) as info:
        pose_samples(read_table(path), order)
    for part in expected:
        assert part in str(info.value), (part, str(info.value))


def test_the_advice_for_a_path_the_arm_cannot_follow_states_the_order():
    from cobot_uk.scenario.recorded import file_advice
    from cobot_uk.trajectories.samples import Samples

    def advice(columns, order="wxyz"):
        return file_advice(Samples(np.zeros(1), np.zeros((1, 7)), None, None, columns), order)

    named = advice(("x", "y", "z", "qw", "qx", "qy", "qz"))
    assert "by its columns' names qw, qx, qy, qz with qw the scalar part" in named
    unnamed = advice(("x", "y", "z", "q3", "q0", "q1", "q2"), "xyzw")
    assert "q0, q1, q2, q3 in the order x, y, z, w" in unnamed and "--quat-order wxyz" in unnamed


def test_an_npz_quat_array_must_have_four_columns(tmp_path):
    from cobot_uk.trajectories.reference_file import ReferenceFileError, read_table

    t, p, xyzw = _pose_path()
    np.savez(tmp_path / "bad.npz", time=t, position=p, quat=xyzw[:, :3])
    with pytest.raises(ReferenceFileError, match=r"column 'quat': must be 2-D \(samples, 4: q0"):
        read_table(tmp_path / "bad.npz")
    np.savez(tmp_path / "twice.npz", time=t, position=p, x=p[:, 0])
    with pytest.raises(ReferenceFileError, match=r"column 'x': is given twice"):
        read_table(tmp_path / "twice.npz")


def test_a_runs_log_given_as_a_reference_is_refused_clearly(tmp_path, capsys):
    out = tmp_path / "run"
    assert main([*JM, "--controller", "pid", "--duration", "0.05", "--out", str(out)]) == 0
    capsys.readouterr()
    path = out / "logs" / "pid.csv"
    code, lines, _ = _run(["--task", "file", "--reference", str(path), "--robot", "joint_module",
                           "--out", str(tmp_path / "o")], tmp_path, capsys)  # fmt: skip
    assert code == 2 and len(lines) == 1
    assert "are a run's log, not a reference" in lines[0], lines[0]


def test_a_bracketed_joint_column_is_an_unknown_column_not_a_traceback(tmp_path, capsys):
    # q[NAME] looked like an .npz array's q[0] and failed on int('panda_joint1')
    path = tmp_path / "ref.csv"
    path.write_text("time,q[panda_joint1]\n" + "".join(f"{0.1 * k:.1f},0\n" for k in range(8)))
    code, lines, _ = _run(["--task", "file", "--reference", str(path), "--out",
                           str(tmp_path / "o")], tmp_path, capsys)  # fmt: skip
    assert code == 2 and "column 'q[panda_joint1]': unknown column" in lines[0], lines


@pytest.mark.parametrize(
    ("encoding", "declared", "error"),
    [("latin-1", "ISO-8859-1", None), ("utf-16", None, None), ("utf-8", None, None),
     ("latin-1", None, "byte 0xe9 on line 2 is not UTF-8"),
     ("utf-8", "no-such-codec", "names the encoding 'no-such-codec'")],
    ids=["latin1-declared", "utf16-bom", "utf8", "latin1-undeclared", "unknown-codec"],
)  # fmt: skip
def test_a_urdf_is_decoded_as_xml_says_or_refused_naming_the_file(encoding, declared, error,
                                                                   tmp_path):  # fmt: skip
    """A URDF's bytes are read as XML reads them (its byte order mark, else its declared
    encoding, else UTF-8): a Latin-1 file that says so runs; one that does not is bad input
    naming the file and the line, never a UnicodeDecodeError."""
    from cobot_uk.robots.custom import urdf_robot
    from tests.conftest import three_link_urdf

    text = three_link_urdf().replace("<robot ", "<!-- caf\xe9 -->\n<robot ", 1)
    text = text.split("?>", 1)[-1].lstrip() if text.startswith("<?xml") else text
    head = f'<?xml version="1.0" encoding="{declared}"?>\n' if declared else ""
    path = tmp_path / "arm.urdf"
    path.write_bytes((head + ("" if head else "\n") + text).encode(encoding))
    if error is None:
        robot = urdf_robot(path)
        assert len(robot.joint_names) == 3
    else:
        with pytest.raises(ScenarioError, match=re.escape(error)) as info:
            urdf_robot(path)
        assert str(path) in str(info.value)
