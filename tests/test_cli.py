"""run_arm.py end to end: files written, schema, and bad input stopping with one clear error."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from cobot_uk.cli.run_arm import main

ROOT = Path(__file__).resolve().parents[1]


def test_writes_metrics_logs_and_plots(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["--robot", "joint_module", "--task", "sine", "--controller", "uk-arc,pid",
                 "--duration", "0.4", "--payload", "1.0", "--initial-offset", "5",
                 "--out", str(out)])  # fmt: skip
    assert code == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["robot"] == "joint_module" and doc["task"] == "sine" and doc["unit"] == "deg"
    assert set(doc["controllers"]) == {"uk-arc", "pid"}
    for m in doc["controllers"].values():
        for key in (
            "rms_error",
            "max_error",
            "steady_error",
            "rms_current_A",
            "current_tv_A_per_s",
        ):
            assert isinstance(m[key], float)
        assert m["max_error"] >= 5.0 - 1e-9  # the initial offset
    header = (out / "logs" / "uk-arc.csv").read_text().splitlines()[0].split(",")
    for col in ("time[s]", "q_ref[joint1][rad]", "q[joint1][rad]", "qdot[joint1][rad/s]",
                "tau[joint1][N m]", "current[joint1][A]", "rho[0][rad/s]",
                "iota[0][-]"):  # fmt: skip
        assert col in header
    for png in ("tracking.png", "error.png", "current.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    scenario = json.loads((out / "scenario.json").read_text())
    assert scenario["plant"]["payload_kg"] == 1.0
    assert "uk-arc" in capsys.readouterr().out


def test_step_task_reports_step_metrics(tmp_path):
    out = tmp_path / "run"
    assert main(["--task", "step", "--controller", "ctc", "--duration", "1.0", "--no-plots",
                 "--out", str(out)]) == 0  # fmt: skip
    m = json.loads((out / "metrics.json").read_text())["controllers"]["ctc"]
    assert {"rise_time_s", "settling_time_s", "overshoot_pct"} <= set(m)
    assert not (out / "tracking.png").exists()


def test_scenario_file_runs(tmp_path):
    out = tmp_path / "run"
    code = main(["--scenario", str(ROOT / "scenarios" / "joint_module_step.toml"),
                 "--controller", "pid", "--duration", "0.2", "--no-plots",
                 "--out", str(out)])  # fmt: skip
    assert code == 0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--payload", "-1"], "--payload must be >= 0"),
        (["--payload", "nan"], "--payload must be finite"),
        (["--duration", "0"], "--duration must be > 0"),
        (["--period", "abc"], "--period must be a number"),
        (["--robot", "kuka"], "--robot must be one of joint_module, panda, ur5 or a URDF file"),
        (["--task", "spiral"], "invalid choice: 'spiral'"),
        (["--task", "circle", "--plane", "xx"], "--plane must be xy, yz, xz or a normal"),
        (["--task", "circle", "--centre", "0,1"], "--centre must be three numbers"),
    ],
)
def test_bad_flags_exit_2_naming_the_flag(args, message, capsys):
    with pytest.raises(SystemExit) as info:
        main(args)
    assert info.value.code == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--controller", "pdi"], "unknown controller 'pdi'; available: "),
        (["--modules", "large"], "--modules goes with --robot PATH.urdf"),
        (["--robot", "nowhere/arm.urdf"], "--robot nowhere/arm.urdf: no such URDF file"),
        (
            ["--robot", "package://x/a.urdf"],
            "only package://example-robot-data/robots/... is known",
        ),
        (["--controller", "nope.mod:Ctl"], "cannot import module 'nope.mod'"),
        (["--controller", "cobot_uk.controllers:Nope"], "module 'cobot_uk.controllers' has no"),
        (
            ["--controller", "cobot_uk.controllers:Gains"],
            "is not a subclass of cobot_uk.controllers",
        ),
        (["--amplitude", "250"], "outside the joint limits"),
        (["--scenario", "nope.toml"], "scenario file not found"),
        (["--task", "sine", "--size", "0.2"], "--size applies to end-effector tasks"),
        (["--task", "circle", "--size", "2.0"], "the task cannot be reached"),
        (
            ["--scenario", str(ROOT / "scenarios" / "joint_module_sine.toml"), "--task", "step"],
            "--task step contradicts the scenario's task 'sine'",
        ),
    ],
)
def test_bad_values_exit_2_with_one_error(args, message, tmp_path, capsys):
    assert main([*args, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("error:") == 1


def test_script_entry_point_help():
    proc = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "run_arm.py"), "--help"],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    assert "--controller" in proc.stdout


def test_main_job_defaults_to_the_panda_with_uk_and_baselines(tmp_path, capsys):
    """`run_arm.py --task sine` (shortened): Panda, UK, its variant and the four baselines."""
    out = tmp_path / "run"
    assert main(["--task", "sine", "--duration", "0.3", "--seed", "4", "--out", str(out)]) == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["robot"] == "panda"
    assert list(doc["controllers"]) == ["uk-arc", "uk-arc-bl", "pid", "smc", "asmc", "ctc"]
    assert len(doc["controllers"]["uk-arc"]["per_joint_rms_error"]) == 7
    html = (out / "animation.html").read_text()
    assert "MeshCat.Viewer" in html and len(html) > 1_000_000  # meshes embedded
    assert json.loads((out / "scenario.json").read_text())["plant"]["seed"] == 4
    assert {"panda_joint7"} <= {c.split("[")[1].rstrip("]") for c in
                                (out / "logs" / "pid.csv").read_text().splitlines()[0].split(",")
                                if "[" in c}  # fmt: skip


@pytest.mark.parametrize("seed", ["-1", str(2**70)])
def test_seed_must_be_an_integer_a_scenario_file_can_hold(seed, capsys):
    with pytest.raises(SystemExit):
        main(["--seed", seed])
    assert f"--seed must be in [0, 2**63 - 1] (a TOML integer, 64-bit signed, so that a " \
           f"scenario file can hold it), got {seed}" in capsys.readouterr().err  # fmt: skip


def test_an_end_effector_task_reports_millimetres_degrees_and_limits(tmp_path, capsys):
    out = tmp_path / "pose"
    args = ["--task", "pose", "--controller", "uk-arc,osc,pid", "--duration", "0.3", "--size",
            "0.05", "--no-animation", "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["unit"]["position"] == "mm" and doc["unit"]["orientation"] == "deg"
    uk = doc["controllers"]["uk-arc"]
    assert {"orientation_max_deg", "residual_max", "sigma_min", "closest_joint_limit_deg"} <= set(
        uk
    )
    assert "sigma_min" not in doc["controllers"]["pid"]  # joint controllers do not log it
    assert len(uk["per_joint_rms_error"]) == 6  # one per row: 3 mm, 3 deg
    assert json.loads((out / "scenario.json").read_text())["task"]["size_m"] == 0.05
    header = (out / "logs" / "osc.csv").read_text().splitlines()[0]
    assert "task_error[3][rad]" in header and "ee_ref[z][m]" in header
    assert "residual[-]" in header  # rows of metres and radians: no one unit
    uk = (out / "logs" / "uk-arc.csv").read_text().splitlines()[0].split(",")
    assert {"rho[0][m/s]", "rho[3][rad/s]", "p3[0][N m]", "Pi[0][-]"} <= set(uk)
    assert "max rot [deg]" in capsys.readouterr().out
    assert {p.name for p in out.glob("*.png")} == {"tracking.png", "error.png", "current.png"}
