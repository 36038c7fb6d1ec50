"""The README's recipes for one's own controller, constraint, module data and arm, followed as
written; and a controller and a constraint written in a package of one's own, run through the
command line."""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _recipes(kind: str) -> list[str]:
    marker = "<!-- recipe -->" if kind == "bash" else f"<!-- recipe: {kind} -->"
    return re.findall(rf"{marker}\n```{kind}\n(.*?)```", README, re.S)


def _commands() -> list[str]:
    lines = [ln.strip() for block in _recipes("bash") for ln in block.splitlines()]
    return [ln for ln in lines if ln and not ln.startswith("#")]


def _workdir(tmp_path: Path) -> Path:
    """A folder laid out like a clone (examples/, scripts/, scenarios/ linked), so that the
    commands' output folders land in it."""
    for name in ("examples", "scripts", "scenarios"):
        (tmp_path / name).symlink_to(ROOT / name)
    return tmp_path


def _run(command: str, cwd: Path, env_extra: dict | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLBACKEND="Agg", **(env_extra or {}))
    words = shlex.split(command)
    while "=" in words[0]:  # leading VAR=value assignments
        key, value = words.pop(0).split("=", 1)
        env[key] = value
    if words[0] == ".venv/bin/python":
        words[0] = sys.executable
    return subprocess.run(words, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def test_the_readme_has_the_recipes():
    commands = _commands()
    assert len(commands) >= 7
    assert any("custom_controller:PDGravity" in c for c in commands)
    assert any("examples/height.toml" in c for c in commands)
    assert any("--robot package://" in c for c in commands)
    assert len(_recipes("toml")) == 1


@pytest.mark.slow
@pytest.mark.parametrize("command", _commands())
def test_each_readme_recipe_runs_as_written(command, tmp_path):
    cwd = _workdir(tmp_path)
    proc = _run(command, cwd)
    assert proc.returncode == 0, proc.stderr[-2000:]
    if "scripts/run_arm.py" not in command:
        assert re.search(r"\d+\.\d{3}", proc.stdout), proc.stdout  # it printed its errors
        return
    out = Path(re.search(r"results written to (\S+)/", proc.stdout).group(1))
    doc = json.loads((cwd / out / "metrics.json").read_text())
    assert doc["controllers"] and all(m["completed"] for m in doc["controllers"].values())
    assert all(np.isfinite(m["rms_error"]) for m in doc["controllers"].values())
    if "--controller" in command:
        wanted = command.split("--controller ")[1].split()[0].split(",")
        assert list(doc["controllers"]) == wanted


def test_the_module_data_recipe_reaches_the_plant_and_the_model():
    from cobot_uk.scenario import build_simulation, scenario_from_mapping

    data = tomllib.loads(_recipes("toml")[0])
    sc = scenario_from_mapping({"robot": {"name": "panda"}, "task": {"amplitude_deg": 5.0}, **data})
    sim = build_simulation(sc, "uk-arc")
    truth = sim.plant.model.dof_armature[sim.plant.dadr]
    modules = sim.actuator.modules
    expected = [120.0**2 * (m.motor.J_rotor + m.reducer.J_input) for m in modules]
    np.testing.assert_allclose(truth, expected, rtol=1e-12)
    assert [m.friction.f_c for m in modules] == pytest.approx([3.5] * 4 + [1.2] * 3)
    assert all(m.reducer.ratio == 120.0 for m in sim.actuator.drive_modules)


PACKAGE = {
    "__init__.py": "",
    "control.py": '''
        from dataclasses import dataclass

        import numpy as np

        from cobot_uk.controllers import Controller, Gains
        from cobot_uk.controllers.base import joint_reference


        @dataclass(frozen=True)
        class StiffGains(Gains):
            kp: float = 400.0  # [1/s^2]
            kd: float = 40.0  # [1/s]


        class Stiff(Controller):
            """Inverse dynamics with the state's M, Cqdot, G and F, written apart."""

            name = "stiff"
            Gains = StiffGains

            def compute(self, state, t, task):
                ref = joint_reference(self, task, t)
                acc = ref.qddot + self.gains.kd * (ref.qdot - state.qdot)
                acc += self.gains.kp * (ref.q - state.q)
                self._tau[:] = state.M @ acc + state.Cqdot + state.G + state.F
                return self._tau
        ''',
    "rows.py": '''
        import numpy as np

        from cobot_uk.constraints import Constraint, ConstraintTerms


        class Hold(Constraint):
            """Every joint held at q0, a plain Constraint: A = I, b = -k (q - q0), c = -k qdot."""

            def __init__(self, q0, k=20.0, bad=False):
                self.n = len(q0)
                self.m = self.n
                self.q0, self.k = np.asarray(q0, dtype=float), float(k)
                self.A = np.eye(self.n, self.n + (1 if bad else 0))
                self.b = np.zeros(self.n)
                self.c = np.zeros(self.n)

            def evaluate(self, state, t):
                np.subtract(state.q, self.q0, out=self.b)
                self.b *= -self.k
                np.multiply(state.qdot, -self.k, out=self.c)
                return ConstraintTerms(self.A, self.b, self.c)


        def hold(robot, k=20.0, bad=False):
            return Hold(robot.home, k, bad)
        ''',
}


def _package(tmp_path: Path) -> Path:
    pkg = tmp_path / "lib" / "mypkg"
    pkg.mkdir(parents=True)
    for name, text in PACKAGE.items():
        (pkg / name).write_text(textwrap.dedent(text))
    return tmp_path / "lib"


def test_a_controller_and_a_constraint_of_ones_own_run_through_the_cli(tmp_path):
    lib = _package(tmp_path)
    env = {"PYTHONPATH": str(lib)}
    run_arm = f"{sys.executable} {ROOT / 'scripts' / 'run_arm.py'}"
    # the main job's scenario, with both controllers' gains in it: one's own class by import path
    main_job = (ROOT / "scenarios" / "panda_sine.toml").read_text()
    main_job = main_job[: main_job.index("# --- gains")]
    own = tmp_path / "own.toml"
    own.write_text(main_job + '[controllers."mypkg.control:Stiff"]\nkp = 400.0\nkd = 40.0\n'
                   "[controllers.ctc]\nkp = 400.0\nkd = 40.0\n")  # fmt: skip
    proc = _run(f"{run_arm} --scenario {own} --duration 1 --no-plots --no-animation "
                f"--out {tmp_path / 'a'}", tmp_path, env)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / "a" / "metrics.json").read_text())
    stiff, ctc = (doc["controllers"][k] for k in ("mypkg.control:Stiff", "ctc"))
    assert (tmp_path / "a" / "logs" / "mypkg_control_Stiff.csv").is_file()
    # the same inverse dynamics as ctc at the same kp, kd -> the same errors
    assert stiff["rms_error"] == pytest.approx(ctc["rms_error"], rel=1e-6)

    scenario = tmp_path / "hold.toml"
    scenario.write_text(
        textwrap.dedent("""
        name = "hold"
        [robot]
        name = "panda"
        [task]
        kind = "custom"
        constraint = "mypkg.rows:hold"
        constraint_options = { k = 20.0 }
        duration_s = 1.0
        initial_offset_deg = 0.0
        [controllers.uk-arc]
    """)
    )
    proc = _run(f"{run_arm} --scenario {scenario} --no-plots --no-animation "
                f"--out {tmp_path / 'b'}", tmp_path, env)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / "b" / "metrics.json").read_text())
    m = doc["controllers"]["uk-arc"]
    assert m["completed"] and doc["unit"] == {"residual": "SI (A qdot - b)"}
    log = np.genfromtxt(tmp_path / "b" / "logs" / "uk-arc.csv", delimiter=",", names=True)
    names = [f"q{j}" for j in range(1, 8)]
    q = np.column_stack([log[f"qpanda_joint{j}rad"] for j in range(1, 8)])
    qdot = np.column_stack([log[f"qdotpanda_joint{j}rads"] for j in range(1, 8)])
    from cobot_uk.robots import load_robot

    home = load_robot("panda").home
    assert np.abs(q - home).max() < np.deg2rad(1.0), names  # every joint held within 1 deg
    rho = np.linalg.norm(qdot + 20.0 * (q - home), axis=1)  # the constraint's residual
    assert m["rms_error"] == pytest.approx(np.sqrt(np.mean(rho**2)), rel=1e-6)

    scenario.write_text(scenario.read_text().replace("{ k = 20.0 }", "{ k = 20.0, bad = true }"))
    proc = _run(f"{run_arm} --scenario {scenario} --no-plots --out {tmp_path / 'c'}", tmp_path,
                env)  # fmt: skip
    assert proc.returncode == 2
    assert "constraint Hold: expected A of shape (7, 7), got (7, 8)" in proc.stderr
    assert not (tmp_path / "c" / "metrics.json").exists()
