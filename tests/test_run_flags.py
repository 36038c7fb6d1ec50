"""run_arm.py's interface: one flag name in every command, scenario keys set from the command
line, recorded runs no longer than their file, logs with units, quaternion orders."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cobot_uk.cli.run_arm import main

ROOT = Path(__file__).resolve().parents[1]
JM = ["--robot", "joint_module", "--no-plots", "--no-animation"]


def _run(argv, tmp_path, capsys):
    """(exit status, the error lines, whether anything was written under tmp_path)."""
    before = {p.name for p in tmp_path.iterdir()}
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    made = {p.name for p in tmp_path.iterdir()} - before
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
    from cobot_uk.cli.run_arm import build_parser, controller_names, resolve

    args = build_parser().parse_args(argv)
    resolved = resolve(args)
    return resolved.scenario, controller_names(args, resolved.scenario, resolved.controllers)


def test_set_values_are_typed_by_the_schema_and_reach_scenario_json(tmp_path, capsys):
    out = tmp_path / "out"
    argv = [*JM, "--controller", "pid", "--duration", "0.05", "--set", "plant.payload_kg=1.5",
            "--set", "controllers.pid.kp=300", "--set", "plant.friction=coulomb_viscous",
            "--set", "plant.ideal_sensors=true", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    capsys.readouterr()
    scenario = _scenario(out)
    assert scenario["plant"]["payload_kg"] == 1.5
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
        (["plant.payload_kg=50"], "--set plant.payload_kg: plant.payload_kg = 50 kg: holding"),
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
