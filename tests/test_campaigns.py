"""Robustness campaigns: the same plants for every controller, failures counted, resumable,
the same numbers on every backend."""

import contextlib
import itertools
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cobot_uk.campaigns import CampaignSpec, Distribution, sample_plants
from cobot_uk.campaigns.report import summary, write_report
from cobot_uk.campaigns.run import plan, run_robustness
from cobot_uk.campaigns.spec import DEFAULTS, campaign_from_mapping
from cobot_uk.campaigns.store import RunStore
from cobot_uk.errors import CobotUKError, InvalidParameterError, ScenarioError
from cobot_uk.robots import ROBOTS
from cobot_uk.scenario.build import build_simulation, resolve_robot
from cobot_uk.scenario.defaults import default_scenario
from tests.conftest import kill_and_wait_for_children, sigint_default

ROOT = Path(__file__).resolve().parents[1]


def _spec(**kw):
    base = dict(robot="joint_module", task="sine", controllers=("uk-arc", "pid"), samples=4,
                duration_s=0.5)  # fmt: skip
    base.update(kw)
    return CampaignSpec(**base)


def test_plants_are_drawn_within_their_ranges_and_do_not_depend_on_the_sample_count():
    sc = default_scenario("panda", "sine")
    robot = resolve_robot(sc)
    spec = CampaignSpec(samples=30)
    plants = sample_plants(spec, sc, robot)
    keys = ("payload_kg", "disturbance_amplitude", "disturbance_frequency_hz")
    p = np.array([[x.parameters[k] for k in keys] for x in plants])
    assert p[:, 0].min() >= 0 and p[:, 0].max() <= 3.0 and p[:, 0].max() > 1.5  # 0 to rated
    assert p[:, 2].min() >= 0.2 and p[:, 2].max() <= 2.0
    fr = [v for x in plants for k, v in x.parameters.items() if k.startswith("friction_scale.")]
    ms = [v for x in plants for k, v in x.parameters.items() if k.startswith("link_mass_scale.")]
    assert 0.5 <= min(fr) < 0.6 and 1.4 < max(fr) <= 1.5  # +-50 %
    assert 0.8 <= min(ms) < 0.85 and 1.15 < max(ms) <= 1.2  # +-20 %
    again = sample_plants(replace(spec, samples=5), sc, robot)
    assert [x.parameters for x in again] == [x.parameters for x in plants[:5]]
    assert len({x.seed for x in plants}) == 30  # each plant its own seed


def test_the_drawn_parameters_are_the_plant_that_runs():
    sc = default_scenario("panda", "sine")
    robot = resolve_robot(sc)
    plant = sample_plants(CampaignSpec(samples=1), sc, robot)[0]
    sim = build_simulation(plant.scenario, "pid")
    base = build_simulation(sc, "pid")
    for j, name in enumerate(robot.joint_names):
        s = plant.parameters[f"friction_scale.{name}"]
        assert sim.actuator.modules[j].friction.f_c == pytest.approx(
            base.actuator.modules[j].friction.f_c / sc.plant.friction_scale * s)  # fmt: skip
        k = plant.parameters[f"k_t_scale.{name}"]
        assert sim.actuator.modules[j].motor.k_t == pytest.approx(robot.modules[j].motor.k_t * k)
    # the controllers are told the nominal model: the drive constants are the robot's
    assert [m.motor.k_t for m in sim.actuator.drive_modules] == [m.motor.k_t for m in
                                                                  robot.modules]  # fmt: skip
    assert sim.plant.disturbance.kind == "sine"
    assert sim.plant.disturbance.amplitude == pytest.approx(
        plant.parameters["disturbance_amplitude"]
    )


def test_every_controller_meets_the_same_plants_and_a_resume_redoes_nothing(tmp_path):
    spec = _spec()
    run = run_robustness(spec, tmp_path, engine="serial")
    assert run.ran_now == 8 and run.complete
    by = {}
    for r in run.records:
        by.setdefault(r["plant"], set()).add((r["plant_seed"], r["controller"]))
    assert all(len({s for s, _ in v}) == 1 and len(v) == 2 for v in by.values())
    again = run_robustness(replace(spec, samples=6), tmp_path, engine="serial")
    assert again.ran_now == 4 and len(again.records) == 12  # only the two new plants ran
    lines = (tmp_path / "runs.jsonl").read_text().splitlines()
    assert len(lines) == 12


def test_a_line_cut_by_a_kill_is_reported_and_the_run_is_redone(tmp_path):
    spec = _spec(samples=2)
    run_robustness(spec, tmp_path, engine="serial")
    store = tmp_path / "runs.jsonl"
    lines = store.read_text().splitlines()
    store.write_text("\n".join(lines[:-1]) + "\n" + lines[-1][:40])  # the last write cut short
    again = run_robustness(spec, tmp_path, engine="serial")
    assert again.cut_lines == 1 and again.ran_now == 1  # the cut run is redone, only it
    assert len(RunStore(tmp_path).records()) == 4 and again.complete


def _lines_whole(path: Path) -> list[dict]:
    """Every line of ``path`` as JSON: the file ends with a newline and holds no torn line."""
    data = path.read_bytes()
    assert not data or data.endswith(b"\n"), data[-80:]
    return [json.loads(line) for line in data.decode().splitlines()]


def test_a_failed_append_and_a_torn_tail_leave_whole_lines_only(tmp_path, monkeypatch):
    """Fuzz class P: a full disk mid-write kept half a line in runs.jsonl, even after the
    resume. A write that fails is cut back to the lines before it; a torn last line (a kill)
    is cut off by repair(), which the next append and a resume call."""
    import errno

    from cobot_uk.campaigns import store as store_module

    store = RunStore(tmp_path)
    store.append({"key": "a", "n": 1})
    real_write = os.write

    def half_then_full(fd, data):  # the disk fills after half the line is written
        real_write(fd, bytes(data[: len(data) // 2]))
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(store_module.os, "write", half_then_full)
    with pytest.raises(OSError, match="No space"):
        store.append({"key": "b", "n": 2, "pad": "x" * 200})
    monkeypatch.setattr(store_module.os, "write", real_write)
    assert [r["key"] for r in _lines_whole(store.path)] == ["a"]
    with store.path.open("ab") as fh:  # a kill mid-write: a torn last line
        fh.write(b'{"key": "c", "n"')
    assert RunStore(tmp_path).repair() == 1
    assert [r["key"] for r in _lines_whole(store.path)] == ["a"]
    with store.path.open("ab") as fh:
        fh.write(b'{"key": "c"')
    store.append({"key": "d"})  # the append cuts the torn tail first
    assert [r["key"] for r in _lines_whole(store.path)] == ["a", "d"]
    assert RunStore(tmp_path).repair() == 0  # whole lines: nothing cut
    (tmp_path / "runs.jsonl").write_bytes(b'{"key": "only a torn line')
    assert RunStore(tmp_path).repair() == 1 and store.path.read_bytes() == b""


IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0


@pytest.mark.skipif(not IS_ROOT or not sys.platform.startswith("linux"),
                    reason="a small tmpfs (a disk that fills) needs root on Linux")  # fmt: skip
def test_appends_on_a_disk_that_fills_keep_whole_lines(tmp_path):
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=16k", "tmpfs", str(mnt)],
                      capture_output=True).returncode:  # fmt: skip
        pytest.skip("mount -t tmpfs failed (a container without the capability)")
    try:
        store = RunStore(mnt)
        written = 0
        with pytest.raises(OSError):
            for k in range(10_000):
                store.append({"key": f"k{k}", "pad": "x" * 300})
                written += 1
        assert [r["key"] for r in _lines_whole(store.path)] == [f"k{k}" for k in range(written)]
        assert written > 10
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


def test_failures_are_counted_and_listed_not_dropped(tmp_path):
    spec = _spec(error_bound=1e-3)  # no run tracks a 60 deg sine within a thousandth of a degree
    run = run_robustness(spec, tmp_path, engine="serial")
    stats = summary(run)
    assert stats["pid"]["failed"] == 4 and stats["pid"]["failure_rate"] == 1.0
    assert stats["pid"]["failed_plants"] == [0, 1, 2, 3]
    rms = stats["pid"]["stats"]["rms_error"]
    assert rms["median"] is None and rms["p95"] is None  # no run survived to make them
    worst = max(r["metrics"]["rms_error"] for r in run.records if r["controller"] == "pid")
    assert rms["worst"] == worst and rms["worst_failed"]  # the failed runs are the worst case
    loose = summary(replace(run, spec=replace(spec, error_bound=1e3)))
    assert loose["pid"]["failed"] == 0 and loose["pid"]["stats"]["rms_error"]["worst"] > 0
    written = {p.name for p in write_report(run, tmp_path, plots=False)}
    assert {"runs.csv", "plants.csv", "summary.json", "summary.md"} <= written
    rows = (tmp_path / "runs.csv").read_text().splitlines()
    assert len(rows) == 1 + 8 and all(",True," in r for r in rows[1:])  # failed, still listed


def test_process_and_serial_give_the_same_numbers(tmp_path):
    spec = _spec(samples=2)
    a = run_robustness(spec, tmp_path / "a", engine="serial")
    b = run_robustness(spec, tmp_path / "b", engine="process", workers=2)
    key = lambda rs: {(r["plant"], r["controller"]): r["metrics"] for r in rs}  # noqa: E731
    assert key(a.records) == key(b.records)


@pytest.mark.slow
@pytest.mark.xdist_group("ray")  # one local Ray cluster at a time under xdist
def test_ray_gives_the_same_numbers_as_local_processes(tmp_path):
    pytest.importorskip("ray", reason="Ray is the optional engine")
    spec = _spec(samples=2)
    a = run_robustness(spec, tmp_path / "a", engine="process", workers=2)
    b = run_robustness(spec, tmp_path / "b", engine="ray", workers=2)
    key = lambda rs: {(r["plant"], r["controller"]): r["metrics"] for r in rs}  # noqa: E731
    assert key(a.records) == key(b.records) and len(a.records) == 4


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"campaign": {"samples": 0}}, "campaign.samples must be a positive integer"),
        ({"campaign": {"controllers": ["pid", "pid"]}}, "names \\['pid'\\] twice"),
        ({"distributions": {"payload": [0, 1]}}, "unknown key 'payload'"),
        ({"distributions": {"friction_scale": [1.5, 0.5]}}, "high 0.5 is below low 1.5"),
        ({"distributions": {"R_scale": [0.0, 1.1]}}, "R_scale.low must be > 0"),
        ({"distributions": {"L_scale": [0.9, "rated"]}}, "'rated' is for payload_kg only"),
        ({"campaign": {"robto": "x"}}, "unknown key\\(s\\) 'robto'"),
    ],
)
def test_bad_campaign_files_name_the_field(data, message):
    with pytest.raises(ScenarioError, match=message):
        campaign_from_mapping(data)


def test_unknown_controller_is_refused_before_any_run(tmp_path):
    with pytest.raises(CobotUKError, match="unknown controller 'pdi'"):
        plan(_spec(controllers=("pdi",)))


def _cli(*args, **kw):
    return subprocess.run([sys.executable, str(ROOT / "scripts" / "campaign.py"), *args],
                          capture_output=True, text=True, **kw)  # fmt: skip


def test_the_cli_runs_resumes_and_refuses_another_campaign_in_the_folder(tmp_path, capsys):
    """campaign.py's main in this process, on its default backend (the process pool): the
    script is that main and its exit status (tests/test_commands.py)."""
    from cobot_uk.cli.campaign import main

    def cli(*args):
        code = main(list(args))
        out, err = capsys.readouterr()
        return code, out, err

    out = tmp_path / "c"
    common = ["--robot", "panda", "--samples", "2", "--duration", "0.3", "--controllers",
              "uk-arc,pid", "--out", str(out), "--no-plots"]  # fmt: skip
    code, stdout, stderr = cli(*common)
    assert code == 0, stderr
    assert "plant-runs per minute" in stdout
    assert {"runs.jsonl", "runs.csv", "runs.parquet", "summary.md", "campaign.json"} <= {
        p.name for p in out.iterdir()}  # fmt: skip
    code, stdout, _ = cli(*common)
    assert code == 0 and "nothing to run" in stdout
    code, _, stderr = cli(*[x if x != "panda" else "ur5" for x in common])
    assert code == 2
    assert "another campaign (it differs in robot ('panda' there, 'ur5' asked))" in stderr
    assert len((out / "runs.jsonl").read_text().splitlines()) == 4


def test_an_interrupted_campaign_keeps_its_finished_runs_and_resumes(tmp_path):
    out = tmp_path / "c"
    args = ["--robot", "panda", "--samples", "6", "--duration", "2", "--controllers",
            "uk-arc,pid", "--out", str(out), "--no-plots", "--workers", "1"]  # fmt: skip
    proc = subprocess.Popen([sys.executable, str(ROOT / "scripts" / "campaign.py"), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=sigint_default)  # fmt: skip
    seen = 0
    for line in proc.stderr:  # wait for three finished runs
        seen += line.startswith("[")
        if seen >= 3:
            break
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in err
    kept = len((out / "runs.jsonl").read_text().splitlines())
    assert 3 <= kept < 12
    assert not (out.parent / f".{out.name}.lock").exists()
    t0 = time.monotonic()
    again = _cli(*args)
    assert again.returncode == 0, again.stderr
    assert again.stderr.count("\n[") + again.stderr.startswith("[") == 12 - kept
    summary_doc = json.loads((out / "summary.json").read_text())
    assert summary_doc["controllers"]["pid"]["runs"] == 6 and time.monotonic() - t0 < 120


@pytest.mark.parametrize("path", sorted((ROOT / "scenarios" / "campaigns").glob("*.toml")),
                         ids=lambda p: p.stem)  # fmt: skip
def test_the_shipped_campaigns_load_and_their_plants_build(path):
    from cobot_uk.campaigns import load_campaign

    spec = replace(load_campaign(path), samples=2)
    _, plants, runs = plan(spec)
    assert len(runs) == 2 * len(spec.controllers) and spec.seed != 1000  # held out from tuning
    assert build_simulation(plants[1].scenario, spec.controllers[0]).run(0.02).completed


def test_throughput_is_measured_afresh_for_each_worker_count():
    from cobot_uk.campaigns.run import measure_throughput

    rates = measure_throughput(_spec(duration_s=0.2), workers=(1,), plants=1)
    assert set(rates) == {1} and rates[1].overall > 0  # 2 runs timed, nothing from a store
    assert rates[1].steady >= rates[1].overall * 0.5  # the same runs, less the first


def test_the_paired_verdict_separates_only_what_the_plants_agree_on(tmp_path):
    from cobot_uk.campaigns.report import paired

    spec = _spec(controllers=("uk-arc", "uk-arc-bl", "pid"), samples=4, error_bound=1e3)
    run = run_robustness(spec, tmp_path, engine="serial")
    pairs = paired(run)
    assert pairs["reference"] == "uk-arc" and set(pairs["controllers"]) == {"uk-arc-bl", "pid"}
    for entry in pairs["controllers"].values():
        assert entry["plants"] == 4 and entry["left_out"] == 0
        for m in ("rms_error", "current_tv_A_per_s"):
            x = entry[m]
            assert x["p5"] <= x["median_ratio"] <= x["p95"]
            assert x["ci95"][0] <= x["median_ratio"] <= x["ci95"][1]
            if x["verdict"] == "lower":
                assert x["median_ratio"] < 0.9 and x["share_lower"] >= 0.9
            elif x["verdict"] == "higher":
                assert x["median_ratio"] > 1.1 and x["share_lower"] <= 0.1
            elif x["verdict"] == "equivalent":
                assert abs(x["median_ratio"] - 1.0) <= 0.1
            else:
                assert x["verdict"] == "mixed" and abs(x["median_ratio"] - 1.0) > 0.1

    # records made up to pin the rule: half the error on every plant is "lower"; half on
    # some and double on others is "mixed"; 1.05x everywhere is equivalent within the margin
    records = [_record("a", p) for p in range(10)]
    records += [_record("half", p, rms_error=0.5) for p in range(10)]
    records += [_record("mixed", p, rms_error=0.5 if p % 2 else 2.0) for p in range(10)]
    records += [_record("near", p, rms_error=1.05) for p in range(10)]
    # within the margin with the plants on no one side: 0.97x and 1.05x, or the same error
    records += [_record("either", p, rms_error=0.97 if p % 2 else 1.05) for p in range(10)]
    records += [_record("same", p) for p in range(10)]
    names = ("a", "half", "mixed", "near", "either", "same")
    fake = replace(run, spec=replace(run.spec, controllers=names), records=records)
    v = {c: e["rms_error"]["verdict"] for c, e in paired(fake)["controllers"].items()}
    assert v == {"half": "lower", "mixed": "mixed", "near": "equivalent",
                 "either": "equivalent", "same": "equivalent"}  # fmt: skip
    write_report(fake, tmp_path / "fake", plots=False)
    text = (tmp_path / "fake" / "summary.md").read_text()
    assert "not a statistical test" in text and "practically equivalent within that margin" in text
    assert "percentile bootstrap over the plants, 10000 resamples, seed 0" in text
    # equivalent within the margin, but higher on every plant: summary.md says so too
    assert ("| near | rms_error | 1.050 | 1.050-1.050 | 1.05-1.05 | 0% of 10 | equivalent, but "
            "higher on 100% |") in text  # fmt: skip
    assert "| either | rms_error | 1.010 |" in text and "| 50% of 10 | equivalent |" in text
    assert "| same | rms_error | 1.000 | 1.000-1.000 | 1.00-1.00 | 0% of 10 | equivalent |" in text
    assert paired(fake)["controllers"]["near"]["rms_error"]["share_higher"] == 1.0


def test_overwrite_never_removes_a_folder_that_holds_no_campaign(tmp_path):
    keep = tmp_path / "mine"
    keep.mkdir()
    (keep / "precious.txt").write_text("x")
    proc = _cli("--robot", "panda", "--samples", "1", "--duration", "0.1", "--controllers",
                "pid", "--out", str(keep), "--overwrite", "--no-plots")  # fmt: skip
    assert proc.returncode == 2 and "holds no campaign" in proc.stderr
    assert (keep / "precious.txt").read_text() == "x"
    here = _cli("--robot", "panda", "--samples", "1", "--out", ".", "--overwrite", cwd=keep)
    assert here.returncode == 2 and (keep / "precious.txt").exists()


def test_a_campaign_on_a_scenario_file_takes_its_task_and_judges_steps_on_the_steady_error():
    spec = CampaignSpec(scenario=str(ROOT / "scenarios" / "panda_step.toml"), samples=1)
    resolved_spec, _, _ = plan(spec)
    assert resolved_spec.task == "step" and resolved_spec.judged_on == "steady_error"
    with pytest.raises(ScenarioError, match="contradicts the scenario file's 'step'"):
        plan(replace(spec, task="p2p"))


def test_a_payload_range_beyond_the_rating_is_refused_before_any_run():
    dist = {k: Distribution(*b) for k, b in DEFAULTS.items()}
    dist["payload_kg"] = Distribution(4.0, 10.0)
    with pytest.raises(CobotUKError, match="beyond the rated payload of 'panda', 3 kg"):
        plan(CampaignSpec(samples=2, distributions=dist))


def test_the_scenarios_own_truth_scales_are_applied_once():
    sc = default_scenario("joint_module", "sine")
    scaled = replace(sc, plant=replace(sc.plant, friction_scale=2.0, k_t_scale=0.5))
    robot = resolve_robot(sc)
    plant = sample_plants(CampaignSpec(samples=1), scaled, robot)[0]
    sim = build_simulation(plant.scenario, "pid")
    f = plant.parameters["friction_scale.joint1"]  # recorded against the nominal module
    assert 1.0 <= f <= 3.0  # 2 x U(0.5, 1.5)
    assert sim.actuator.modules[0].friction.f_c == pytest.approx(robot.modules[0].friction.f_c * f)
    k = plant.parameters["k_t_scale.joint1"]
    assert sim.actuator.modules[0].motor.k_t == pytest.approx(robot.modules[0].motor.k_t * k)


def test_the_resume_key_changes_with_the_module_data(tmp_path):
    import shutil

    from cobot_uk.campaigns.store import code_version

    a, b = tmp_path / "a", tmp_path / "b"
    shutil.copytree(ROOT / "models", a)
    shutil.copytree(ROOT / "models", b)
    assert code_version(a) == code_version(ROOT / "models")  # the same data, the same key
    text = (b / "joint_modules.toml").read_text().replace("ratio = 100.0", "ratio = 101.0", 1)
    (b / "joint_modules.toml").write_text(text)  # (the version is cached per folder: b is new)
    assert code_version(a) != code_version(b)  # a gear ratio edited: the old runs are not reused


USER_LAW = '''"""A controller of the user's own (written by the test): PD plus gravity."""
from dataclasses import dataclass

import numpy as np

from cobot_uk.controllers import Controller, Gains
from cobot_uk.controllers.base import joint_reference
from {pkg}.law import STIFFNESS


@dataclass(frozen=True)
class MyGains(Gains):
    bandwidth: float = 20.0


class MyPD(Controller):
    name = "my-pd"
    Gains = MyGains

    def compute(self, state, t, task):
        ref = joint_reference(self, task, t)
        j, w = self.context.inertia, self.gains.bandwidth
        damping = 2.0 * j * w * (ref.qdot - state.qdot)
        self._tau[:] = STIFFNESS * j * w**2 * (ref.q - state.q) + damping + state.G + state.F
        return self._tau
'''


def _user_package(root: Path, name: str, stiffness: float = 1.0) -> Path:
    """A package ``name`` of the user's in ``root``: a controller module that imports a
    helper of its own package; returns the controller's file."""
    pkg = root / name
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "law.py").write_text(f"STIFFNESS = {stiffness!r}\n")
    (pkg / "ctrl.py").write_text(USER_LAW.format(pkg=name))
    return pkg / "ctrl.py"


def _edit(path: Path, old: str, new: str) -> None:
    """Edit a source file as a user would, its time stamp moved on (Python's bytecode cache
    goes by the file's mtime in whole seconds and its size)."""
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new))
    t = path.stat().st_mtime + 2.0
    os.utime(path, (t, t))


def test_a_user_controller_edited_between_two_calls_has_its_runs_redone(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    ctrl = _user_package(tmp_path, "userlab_edit")
    spec = _spec(controllers=("userlab_edit.ctrl:MyPD", "pid"), samples=2, duration_s=0.2)
    first = run_robustness(spec, tmp_path / "c", engine="serial")
    assert first.ran_now == 4
    ours = {r["plant"]: r["metrics"]["rms_error"] for r in first.records
            if r["controller"] == spec.controllers[0]}  # fmt: skip
    _edit(ctrl, "damping = 2.0", "damping = 3.0")  # the law's damping: its file edited
    second = run_robustness(spec, tmp_path / "c", engine="serial")
    assert second.ran_now == 2  # the user's controller's runs, not pid's
    again = {r["plant"]: r["metrics"]["rms_error"] for r in second.records
             if r["controller"] == spec.controllers[0]}  # fmt: skip
    assert all(again[p] != ours[p] for p in ours)  # the edited law ran, not the imported one
    _edit(tmp_path / "userlab_edit" / "law.py", "1.0", "1.5")  # a module of its own it imports
    third = run_robustness(spec, tmp_path / "c", engine="serial")
    assert third.ran_now == 2 and len(RunStore(tmp_path / "c").records()) == 8
    keys = {r["key"] for r in third.records}
    assert len(keys) == 4 and {r["controller"] for r in third.records} == set(spec.controllers)


def test_an_unchanged_user_controller_resumes_even_when_its_file_is_touched(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    ctrl = _user_package(tmp_path, "userlab_same")
    spec = _spec(controllers=("userlab_same.ctrl:MyPD",), samples=2, duration_s=0.2)
    assert run_robustness(spec, tmp_path / "c", engine="serial").ran_now == 2
    t = ctrl.stat().st_mtime + 5.0
    os.utime(ctrl, (t, t))  # saved again, the same text: the same code
    again = run_robustness(spec, tmp_path / "c", engine="serial")
    assert again.ran_now == 0 and again.complete
    record = again.records[0]
    assert record["gains"] == {"bandwidth": 20.0}  # the default it ran with, recorded
    assert set(record["user_code"]) == {"userlab_same.ctrl:MyPD"}


def test_a_run_is_keyed_by_its_controllers_effective_gains(tmp_path):
    base = (ROOT / "scenarios" / "joint_module_sine.toml").read_text()
    files = {}
    for name, table in (("plain", ""), ("explicit", "bandwidth = 20.0\n"),
                        ("changed", "bandwidth = 25.0\n")):  # fmt: skip
        text = base.replace("[controllers.pid]\n", f"[controllers.pid]\n{table}")
        files[name] = tmp_path / f"{name}.toml"
        files[name].write_text(text)
    keys = {}
    for name, path in files.items():
        _, _, runs = plan(_spec(scenario=str(path), controllers=("uk-arc", "pid"), samples=1))
        keys[name] = {r.controller: r.key for r in runs}
        pid = next(r for r in runs if r.controller == "pid")
        assert pid.effective_gains["bandwidth"] == (25.0 if name == "changed" else 20.0)
        assert pid.effective_gains.keys() >= {"kp", "ki", "kd", "derivative_filter_hz"}
    assert keys["plain"] == keys["explicit"]  # the default given or not: the same run
    assert keys["changed"]["pid"] != keys["plain"]["pid"]  # another gain: run again
    assert keys["changed"]["uk-arc"] == keys["plain"]["uk-arc"]  # another's gain: kept
    from cobot_uk.campaigns.store import plain

    # gains as a record stores them: what JSON holds, whatever types the controller used
    got = plain({"a": np.array([1.0, 2.0]), "b": (np.float32(1.5),), "c": np.int64(3)})
    assert got == {"a": [1.0, 2.0], "b": [1.5], "c": 3} and json.dumps(got)


def test_a_campaign_is_keyed_by_the_source_of_its_scenarios_constraint(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    module = tmp_path / "userlab_height.py"
    module.write_text((ROOT / "examples" / "custom_constraint.py").read_text())
    text = (ROOT / "examples" / "height.toml").read_text()
    scenario = tmp_path / "height.toml"
    scenario.write_text(text.replace("custom_constraint:height", "userlab_height:height"))
    spec = CampaignSpec(scenario=str(scenario), controllers=("uk-arc",), samples=1)
    _, _, before = plan(spec)
    assert set(before[0].user_code) == {"userlab_height:height"}
    _, _, same = plan(spec)
    assert same[0].key == before[0].key
    # the reference's shape edited, not a gain: the key changes by the file's source alone
    _edit(module, "return self.z0 + a * s,", "return self.z0 + 0.5 * a * s,")
    _, _, after = plan(spec)
    assert after[0].effective_gains == before[0].effective_gains
    assert after[0].user_code != before[0].user_code
    assert after[0].key != before[0].key  # the constraint's file edited: not the same run
    _edit(module, "kappa=20.0", "kappa=25.0")  # its default rate: the gains say so too
    _, _, faster = plan(spec)
    assert faster[0].effective_gains["kappa"] == 25.0 and faster[0].key != after[0].key


def test_a_user_modules_sources_are_its_own_not_the_library_nor_installed(tmp_path, monkeypatch):
    from cobot_uk.imports import import_paths_in, sources_digest, user_sources

    monkeypatch.syspath_prepend(str(tmp_path))
    pkg = tmp_path / "userlab_tree"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "helpers.py").write_text("K = 1\n")
    (pkg / "unused.py").write_text("U = 1\n")
    (tmp_path / "userlab_beside.py").write_text("B = 1\n")
    (pkg / "ctrl.py").write_text("import numpy as np\nimport json\nimport userlab_beside\n"
                                 "from cobot_uk.controllers import Controller\n"
                                 "from .sub.helpers import K\n")  # fmt: skip
    files = [p.relative_to(tmp_path).as_posix() for p in user_sources("userlab_tree.ctrl")]
    # dependencies first, in the order imported; not numpy, json nor cobot_uk
    assert files == ["userlab_tree/__init__.py", "userlab_beside.py",
                     "userlab_tree/sub/__init__.py", "userlab_tree/sub/helpers.py",
                     "userlab_tree/ctrl.py"]  # fmt: skip
    before = sources_digest("userlab_tree.ctrl:C")
    (pkg / "unused.py").write_text("U = 2\n")  # not imported: not part of it
    assert sources_digest("userlab_tree.ctrl:C") == before
    (pkg / "sub" / "helpers.py").write_text("K = 2\n")
    assert sources_digest("userlab_tree.ctrl:C") != before
    assert sources_digest("cobot_uk.controllers:PIDController") == ""  # the code's version
    # installed among site-packages: its own package is the user's, not its neighbours there
    for folder in ("lab", "site-packages"):
        root = tmp_path / folder
        (root / "userlab_inst").mkdir(parents=True)
        (root / "userlab_inst" / "__init__.py").write_text("from . import ctrl\n")
        (root / "userlab_inst" / "ctrl.py").write_text("import userlab_neighbour\n")
        (root / "userlab_neighbour.py").write_text("N = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path / "site-packages"))
    assert [p.name for p in user_sources("userlab_inst.ctrl")] == ["ctrl.py", "__init__.py"]
    before = sources_digest("userlab_inst.ctrl:C")
    (tmp_path / "site-packages" / "userlab_neighbour.py").write_text("N = 2\n")
    assert sources_digest("userlab_inst.ctrl:C") == before  # another installed package
    monkeypatch.syspath_prepend(str(tmp_path / "lab"))  # the same beside it in a folder
    assert [p.name for p in user_sources("userlab_inst.ctrl")] == [
        "userlab_neighbour.py", "ctrl.py", "__init__.py"]  # fmt: skip
    found = import_paths_in({"task": {"constraint": "a.b:c"}, "x": ["C:/data", "pkg://u"],
                             "name": "panda_sine#plant0"})  # fmt: skip
    assert found == ["a.b:c"]


def _value_module(root: Path, package: str, value: int) -> Path:
    """A package ``package`` in ``root`` whose module ``m`` holds ``class C: V = value``."""
    (root / package).mkdir()
    (root / package / "__init__.py").write_text("")
    (root / package / "m.py").write_text(f"class C:\n    V = {value}\n")
    return root / package / "m.py"


def test_a_user_module_imported_before_its_edit_is_imported_afresh(tmp_path, monkeypatch):
    import importlib

    from cobot_uk.imports import load_object

    monkeypatch.syspath_prepend(str(tmp_path))
    module = _value_module(tmp_path, "userlab_early", 1)
    assert importlib.import_module("userlab_early.m").C.V == 1  # a notebook's own import
    _edit(module, "V = 1", "V = 2")  # then the file edited, then the campaign asks for it
    assert load_object("userlab_early.m:C", "controller").V == 2  # not the old class
    assert load_object("userlab_early.m:C", "controller").V == 2  # (and not reloaded again)
    assert sys.modules["userlab_early.m"].C.V == 2


def test_an_installed_package_is_never_imported_afresh(tmp_path, monkeypatch):
    import importlib

    from cobot_uk.imports import load_object

    site = tmp_path / "site-packages"  # as pip installs it
    site.mkdir()
    monkeypatch.syspath_prepend(str(site))
    module = _value_module(site, "userlab_site", 1)
    early = importlib.import_module("userlab_site.m").C  # imported before (NumPy, say)
    assert load_object("userlab_site.m:C", "controller") is early  # taken as it is
    assert load_object("numpy:pi", "constant") == np.pi and np.exceptions  # NumPy intact
    _edit(module, "V = 1", "V = 2")  # upgraded under the running process
    with pytest.raises(ScenarioError, match=r"'userlab_site\.m' is installed .* start a new"):
        load_object("userlab_site.m:C", "controller")


def test_a_user_module_imported_under_two_names_is_fresh_under_both(tmp_path, monkeypatch):
    from cobot_uk.imports import load_object

    module = _value_module(tmp_path, "userlab_twice", 1)
    monkeypatch.syspath_prepend(str(tmp_path / "userlab_twice"))  # `m` is also a module
    monkeypatch.syspath_prepend(str(tmp_path))
    both = ("userlab_twice.m:C", "m:C")
    assert [load_object(x, "controller").V for x in both] == [1, 1]
    for value in (2, 3):
        _edit(module, f"V = {value - 1}", f"V = {value}")
        assert [load_object(x, "controller").V for x in both] == [value, value]
        assert [load_object(x, "controller").V for x in reversed(both)] == [value, value]
    main = type(sys)("__main__")  # the same file run as the script: never run again
    main.__file__ = str(module)
    monkeypatch.setitem(sys.modules, "__main__", main)
    _edit(module, "V = 3", "V = 4")
    assert load_object("userlab_twice.m:C", "controller").V == 4
    assert sys.modules["__main__"] is main and not hasattr(main, "C")


def test_a_user_module_that_does_not_parse_is_named_with_its_line(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    (tmp_path / "userlab_broken.py").write_text("x = 1\ndef f(:\n")
    with pytest.raises(ScenarioError, match=r"userlab_broken\.py, line 2"):
        plan(_spec(controllers=("userlab_broken:Ctrl",)))


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_the_default_campaign_runs_on_every_shipped_robot(robot):
    spec, plants, runs = plan(CampaignSpec(robot=robot, samples=3))
    rated = resolve_robot(default_scenario(robot, "sine")).rated_payload_kg
    payloads = [p.parameters["payload_kg"] for p in plants]
    assert rated is not None and all(0.0 <= x <= rated for x in payloads)
    assert len(runs) == 3 * len(spec.controllers)
    if robot == "joint_module":  # the bench's loads reach 1 kg (the paper's experiments)
        assert rated == 1.0
    # its sine starts 20 deg away: the max error is that offset, the steady error is judged
    offset = default_scenario(robot, "sine").task.initial_offset_deg
    assert spec.judged_on == ("steady_error" if offset else "max_error")
    assert offset or robot != "joint_module"
    pinned = plan(CampaignSpec(robot=robot, samples=1, failure_metric="max_error"))[0]
    assert pinned.judged_on == "max_error"  # named in the campaign: kept


def test_a_campaign_folder_grows_with_a_controller_and_reports_all_it_holds(tmp_path, capsys):
    from cobot_uk.cli.campaign import main

    def cli(*args):  # the command in this process (what a second process would do, faster)
        code = main([*args, "--robot", "joint_module", "--out", str(out), "--no-plots",
                     "--backend", "serial"])  # fmt: skip
        return code, *capsys.readouterr()

    out = tmp_path / "c"
    code, _, err = cli("--duration", "0.2", "--samples", "2", "--controller", "pid")
    assert code == 0, err
    code, std, err = cli("--duration", "0.2", "--samples", "2", "--controllers", "pid,ctc")
    assert code == 0, err
    assert "extending the campaign with ctc: the finished runs of pid are kept" in err
    assert "resuming: 2 already done" in std and err.count("] plant") == 2
    code, std, err = cli("--duration", "0.2", "--samples", "1", "--controller", "ctc")
    assert code == 0, err
    assert "holds 2 plants, more than the 1 asked: all 2 are reported" in err
    assert "also holds pid" in err and "nothing to run" in std
    doc = json.loads((out / "summary.json").read_text())
    assert {c: s["runs"] for c, s in doc["controllers"].items()} == {"pid": 2, "ctc": 2}
    assert "2 plants" in (out / "summary.md").read_text().splitlines()[0]
    assert json.loads((out / "campaign.json").read_text())["samples"] == 2
    assert len((out / "runs.jsonl").read_text().splitlines()) == 4
    code, _, err = cli("--duration", "0.4", "--samples", "1", "--controller", "pid")
    assert code == 2 and "differs in duration_s (0.2 there, 0.4 asked));" in err  # that alone


def test_a_call_that_asks_for_less_than_the_folder_holds_runs_only_what_it_asks(tmp_path, capsys):
    from cobot_uk.cli.campaign import main

    out = tmp_path / "c"

    def cli(*args):
        code = main([*args, "--robot", "joint_module", "--duration", "0.2", "--out", str(out),
                     "--no-plots", "--backend", "serial"])  # fmt: skip
        return code, *capsys.readouterr()

    assert cli("--samples", "2", "--controller", "pid,ctc")[0] == 0
    store = out / "runs.jsonl"
    lines = store.read_text().splitlines()
    first = next(
        x for x in lines if (json.loads(x)["plant"], json.loads(x)["controller"]) == (0, "pid")
    )
    store.write_text(first + "\n")  # as if stopped after its first run
    code, std, err = cli("--samples", "1", "--controller", "ctc")
    assert code == 0, err
    assert "1 plants x 1 controllers = 1 runs" in std
    assert err.count("] plant") == 1 and "plant    0 ctc" in err  # the one run asked for
    assert "2 of the folder's 4 runs are not finished" in err
    assert "run with --samples 2 --controller pid,ctc to finish them" in err
    doc = json.loads((out / "summary.json").read_text())  # all the folder holds, reported
    assert {c: s["runs"] for c, s in doc["controllers"].items()} == {"pid": 1, "ctc": 1}
    code, std, err = cli("--samples", "2", "--controller", "pid,ctc")  # the folder's campaign
    assert code == 0 and err.count("] plant") == 2 and "not finished" not in err
    assert "resuming: 2 already done" in std and len(store.read_text().splitlines()) == 4


def test_a_file_edited_while_the_command_starts_still_has_the_asked_runs_run(
    tmp_path, monkeypatch, capsys
):
    import cobot_uk.campaigns.run as campaign_run
    from cobot_uk.cli.campaign import main

    monkeypatch.syspath_prepend(str(tmp_path))
    ctrl = _user_package(tmp_path, "userlab_race")
    original = campaign_run.run_robustness

    def edited_first(*args, **kwargs):  # saved between the command's plan and its runs
        _edit(ctrl, "damping = 2.0", "damping = 3.0")
        return original(*args, **kwargs)

    monkeypatch.setattr(campaign_run, "run_robustness", edited_first)
    code = main(["--robot", "joint_module", "--samples", "1", "--duration", "0.2",
                 "--controller", "userlab_race.ctrl:MyPD", "--out", str(tmp_path / "c"),
                 "--no-plots", "--backend", "serial"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 0, err
    assert err.count("] plant") == 1 and "not finished" not in err  # run, under the new key
    record = json.loads((tmp_path / "c" / "runs.jsonl").read_text())
    assert (
        record["user_code"]
        == plan(_spec(controllers=("userlab_race.ctrl:MyPD",), samples=1, duration_s=0.2))[2][
            0
        ].user_code
    )


def test_a_controller_the_folder_holds_that_no_longer_imports_is_named_as_the_folders(
    tmp_path, monkeypatch, capsys
):
    import importlib

    from cobot_uk.cli.campaign import main

    monkeypatch.syspath_prepend(str(tmp_path))
    _user_package(tmp_path, "userlab_gone")
    args = ["--robot", "joint_module", "--samples", "1", "--duration", "0.2", "--out",
            str(tmp_path / "c"), "--no-plots", "--backend", "serial"]  # fmt: skip
    assert main([*args, "--controller", "userlab_gone.ctrl:MyPD,pid"]) == 0
    (tmp_path / "userlab_gone").rename(tmp_path / "elsewhere")  # another shell, another path
    for name in [n for n in sys.modules if n.startswith("userlab_gone")]:
        monkeypatch.delitem(sys.modules, name)
    importlib.invalidate_caches()
    capsys.readouterr()
    assert main([*args, "--controller", "pid"]) == 2  # asked for pid alone
    err = capsys.readouterr().err
    assert f"--out {tmp_path / 'c'} also holds the runs of userlab_gone.ctrl:MyPD" in err
    assert "cannot import module 'userlab_gone.ctrl'" in err and "Traceback" not in err


def test_the_progress_line_shows_the_judged_metric_and_marks_a_failed_run(tmp_path, capsys):
    from cobot_uk.cli.campaign import main

    lines = {}
    for bound in ("1e-6", "1e3"):  # every run beyond the bound, then none
        code = main(["--robot", "joint_module", "--duration", "0.2", "--samples", "1",
                     "--controller", "pid", "--error-bound", bound, "--out",
                     str(tmp_path / bound), "--no-plots", "--backend", "serial"])  # fmt: skip
        err = capsys.readouterr().err
        assert code == 0, err
        lines[bound] = next(x for x in err.splitlines() if "] plant" in x)
    # the joint module's sine starts 20 deg off: judged on its steady error, and so shown
    steady = json.loads((tmp_path / "1e3" / "runs.jsonl").read_text())["metrics"]["steady_error"]
    assert f"pid        steady {steady:8.3g} deg  (failed)" in lines["1e-6"]
    assert f"pid        steady {steady:8.3g} deg   " in lines["1e3"]
    assert "(failed)" not in lines["1e3"]


def test_the_controller_flag_is_the_run_commands_name_and_accepts_the_plural():
    from cobot_uk.cli.campaign import build_parser

    parser = build_parser()
    for flag in ("--controller", "--controllers"):
        assert parser.parse_args([flag, "pid,ctc", "--out", "x"]).controllers == "pid,ctc"
    assert "--controller NAMES, --controllers NAMES" in parser.format_help()


def _record(c, p, completed=True, **metrics):
    base = {"rms_error": 1.0, "max_error": 1.0, "steady_error": 1.0, "rms_current_A": 1.0,
            "current_tv_A_per_s": 1.0}  # fmt: skip
    return {"key": f"{c}/{p}", "plant": p, "plant_seed": p, "controller": c, "steps": 1,
            "completed": completed, "message": "", "metrics": {**base, **metrics}}  # fmt: skip


def test_the_worst_case_counts_the_failed_runs(tmp_path):
    run = run_robustness(_spec(controllers=("pid",), samples=1, duration_s=0.1), tmp_path,
                         engine="serial")  # fmt: skip
    spec = replace(
        run.spec,
        controllers=("ok", "beyond", "diverged"),
        error_bound=5.0,
        failure_metric="max_error",
    )
    records = [_record("ok", p, max_error=1.0 + p) for p in range(4)]
    records += [_record("beyond", p, max_error=1.0 + p) for p in range(3)]
    records += [_record("beyond", 3, max_error=7.0, rms_error=0.5)]  # left the 5 deg bound
    records += [_record("diverged", p) for p in range(3)]
    records += [_record("diverged", 3, completed=False, max_error=0.2)]  # its numbers: partial
    fake = replace(run, spec=spec, records=records)
    stats = summary(fake)
    ok, beyond, div = (stats[c]["stats"]["max_error"] for c in spec.controllers)
    assert ok["worst"] == 4.0 and not ok["worst_failed"]
    assert beyond["worst"] == 7.0 and beyond["worst_failed"] and beyond["worst_plant"] == 3
    assert beyond["median"] == 2.0  # the median and 95th percentile: of the survivors
    assert beyond["p95"] == pytest.approx(2.9)
    assert stats["beyond"]["stats"]["rms_error"]["worst"] == 1.0  # the failed run is not worst
    assert div["worst"] is None and div["worst_diverged"] and div["worst_plant"] == 3
    write_report(fake, tmp_path / "r", plots=False)
    text = (tmp_path / "r" / "summary.md").read_text()
    assert "/ 7 (failed, plant 3) |" in text and "/ diverged (plant 3) |" in text
    json.loads((tmp_path / "r" / "summary.json").read_text())  # no NaN, no infinity


def test_the_bootstrap_interval_holds_the_median_and_narrows_with_more_plants():
    from cobot_uk.campaigns.report import bootstrap_interval

    rng = np.random.default_rng(3)
    ratios = np.exp(rng.normal(np.log(0.9), 0.2, 640))  # per-plant ratios about 0.9
    widths = []
    for n in (10, 40, 160, 640):
        x = ratios[:n]
        lo, hi = bootstrap_interval(x)
        assert lo <= np.median(x) <= hi and lo < hi
        assert bootstrap_interval(x) == (lo, hi)  # seeded: the same store, the same summary
        widths.append(hi - lo)
    assert all(b < a for a, b in itertools.pairwise(widths))
    assert widths[-1] < 0.35 * widths[0]  # about 1/sqrt(n): 1/8 from 10 to 640 plants
    # enough resamples that the seed hardly moves the ends (a small part of the width)
    other = bootstrap_interval(ratios[:40], seed=1)
    lo, hi = bootstrap_interval(ratios[:40])
    assert abs(other[0] - lo) < 0.1 * (hi - lo) and abs(other[1] - hi) < 0.1 * (hi - lo)
    assert bootstrap_interval([2.0]) == (2.0, 2.0)
    with pytest.raises(ValueError, match="finite"):
        bootstrap_interval([1.0, float("nan")])


def test_an_arm_without_a_rating_is_told_how_to_give_one(tmp_path):
    text = (ROOT / "scenarios" / "xarm7_sine.toml").read_text()
    unrated = "\n".join(x for x in text.splitlines() if not x.startswith("rated_payload_kg"))
    path = tmp_path / "arm.toml"
    path.write_text(unrated)
    with pytest.raises(CobotUKError, match=r"no rated payload; give a number, or robot\.rated"):
        plan(CampaignSpec(scenario=str(path), samples=1))
    _, plants, _ = plan(CampaignSpec(scenario=str(ROOT / "scenarios" / "xarm7_sine.toml"),
                                     controllers=("pid",), samples=2))  # fmt: skip
    assert all(0.0 <= p.parameters["payload_kg"] <= 3.5 for p in plants)  # its own rating


def test_another_campaign_is_named_by_what_differs_alone():
    from cobot_uk.campaigns.spec import differences, grown, spec_doc

    stored = spec_doc(_spec(samples=4, controllers=("uk-arc", "pid")))
    assert differences(stored, _spec(samples=2, controllers=("ctc",))) == []  # it may grow
    assert differences(stored, _spec(duration_s=None, samples=9)) == [
        "duration_s (0.5 there, the scenario's asked)"]  # fmt: skip
    # an unset field named by what it stands for: a folder of an older campaign.py judged the
    # joint module's sine (it starts 20 deg off) on the max error, by the task's default
    older = {**stored, "failure_metric": None}
    assert differences(older, _spec(failure_metric="steady_error")) == [
        "failure_metric (max_error by default there, 'steady_error' asked)"]  # fmt: skip
    scenario = str(ROOT / "scenarios" / "joint_module_sine.toml")
    assert differences(stored, _spec(scenario=scenario)) == [
        f"scenario (the robot's own there, {scenario!r} asked)"]  # fmt: skip
    wider = dict(DEFAULTS, friction_scale=(0.4, 1.5))
    other = _spec(distributions={k: Distribution(*b) for k, b in wider.items()}, seed=3)
    assert differences(stored, other) == [
        "seed (0 there, 3 asked)",
        "distributions.friction_scale ({'low': 0.5, 'high': 1.5} there, {'low': 0.4, "
        "'high': 1.5} asked)"]  # fmt: skip
    spec, notes = grown(stored, _spec(samples=2, controllers=("ctc", "pid")))
    assert spec.samples == 4 and spec.controllers == ("uk-arc", "pid", "ctc")
    assert len(notes) == 3 and "4 plants, more than the 2 asked" in notes[0]
    assert "with ctc" in notes[1] and "also holds uk-arc" in notes[2]
    assert grown(stored, _spec(samples=6, controllers=("uk-arc", "pid"))) == (
        _spec(samples=6, controllers=("uk-arc", "pid")),
        [],
    )  # more plants: no note


@pytest.mark.slow
def test_the_command_redoes_a_user_controllers_runs_after_its_file_is_edited(tmp_path):
    ctrl = _user_package(tmp_path, "userlab_cli")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)])}
    args = ["--robot", "joint_module", "--samples", "2", "--duration", "0.2", "--controller",
            "userlab_cli.ctrl:MyPD,pid", "--out", str(tmp_path / "c"), "--no-plots",
            "--workers", "2"]  # fmt: skip
    first = _cli(*args, env=env)
    assert first.returncode == 0, first.stderr
    same = _cli(*args, env=env)
    assert same.returncode == 0 and "nothing to run" in same.stdout
    _edit(ctrl, "damping = 2.0", "damping = 3.0")  # between two calls, as a user would
    edited = _cli(*args, env=env)
    assert edited.returncode == 0, edited.stderr
    assert "resuming: 2 already done" in edited.stdout  # pid's two runs
    assert edited.stderr.count("] plant") == 2 and "userlab_cli.ctrl:MyPD" in edited.stderr


# ---- issue 19: links, locks, repeated lines ---------------------------------------------------


def _cli_here(capsys, *args):
    """campaign.py's main in this process: (exit status, stdout, stderr)."""
    from cobot_uk.cli.campaign import main

    code = main([*args, "--no-plots", "--backend", "serial"])
    return code, *capsys.readouterr()


JM_CAMPAIGN = ["--robot", "joint_module", "--duration", "0.2", "--controller", "pid"]


def test_a_campaign_into_a_link_to_a_folder_being_written_is_refused(tmp_path, capsys):
    from cobot_uk.outputs import FolderLock

    folder, link = tmp_path / "c", tmp_path / "link"
    folder.mkdir()
    link.symlink_to(folder)
    with FolderLock(folder):  # a campaign running into the folder itself
        code, _, err = _cli_here(capsys, *JM_CAMPAIGN, "--samples", "1", "--out", str(link))
    assert code == 2 and "another run" in err and str(tmp_path / ".c.lock") in err
    assert list(folder.iterdir()) == []
    code, _, err = _cli_here(capsys, *JM_CAMPAIGN, "--samples", "1", "--out", str(link))
    assert code == 0, err
    assert link.is_symlink() and (folder / "runs.jsonl").is_file()
    # --overwrite through the link starts afresh in its folder and keeps the link
    code, _, err = _cli_here(capsys, *JM_CAMPAIGN, "--samples", "1", "--seed", "3",
                             "--out", str(link), "--overwrite")  # fmt: skip
    assert code == 0, err
    assert link.is_symlink() and json.loads((folder / "campaign.json").read_text())["seed"] == 3


def test_a_run_written_twice_into_the_store_is_counted_once(tmp_path, capsys):
    out = tmp_path / "c"
    args = [*JM_CAMPAIGN, "--samples", "2", "--out", str(out)]
    assert _cli_here(capsys, *args)[0] == 0
    store = out / "runs.jsonl"
    lines = store.read_text().splitlines()
    store.write_text("\n".join([*lines, *lines, lines[0]]) + "\n")  # two campaigns at once
    assert [r["key"] for r in RunStore(out).records()] == [json.loads(x)["key"] for x in lines]
    code, std, err = _cli_here(capsys, *args)
    assert code == 0 and "nothing to run" in std
    assert "3 line(s) of runs.jsonl repeat a run it already holds" in err
    doc = json.loads((out / "summary.json").read_text())
    assert doc["controllers"]["pid"]["runs"] == 2
    assert len((out / "runs.csv").read_text().splitlines()) == 1 + 2


FAILING_LAWS = '''"""Controllers of the user's own that fail (written by the test)."""
from cobot_uk.controllers.pid import PIDController as PID


class Raises(PID):
    name = "raises"

    def compute(self, state, t, task):
        if t > 0.05:
            raise ValueError("the user's law broke")
        return super().compute(state, t, task)


class Exits(PID):
    name = "exits"

    def compute(self, state, t, task):
        raise SystemExit(0)
'''


def _failing_laws(root: Path) -> tuple[str, str]:
    (root / "userlab_failing.py").write_text(FAILING_LAWS)
    return "userlab_failing:Raises", "userlab_failing:Exits"


@pytest.mark.parametrize("engine", ["serial", "process"])
def test_a_controller_that_raises_is_a_failed_run_counted_and_listed(engine, tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    raises, exits = _failing_laws(tmp_path)
    spec = _spec(controllers=(raises, exits, "pid"), samples=2, duration_s=0.2)
    run = run_robustness(spec, tmp_path / "c", engine=engine, workers=2)
    assert run.complete and run.ran_now == 6  # the campaign went on past every failure
    by = {(r["plant"], r["controller"]): r for r in run.records}
    for plant in (0, 1):
        assert by[(plant, "pid")]["completed"] and "raised" not in by[(plant, "pid")]
        broke, left = by[(plant, raises)], by[(plant, exits)]
        assert not broke["completed"] and broke["raised"] == "ValueError"
        assert broke["message"].startswith("controller 'raises' on 'joint_module' failed at t = ")
        assert "its compute raised ValueError: the user's law broke" in broke["message"]
        assert "userlab_failing.py:10 in compute" in broke["message"]
        assert broke["steps"] < 200  # stopped where it raised (its finished steps: the runner's)
        assert not left["completed"] and left["raised"] == "SystemExit"
    stats = summary(run)
    assert stats[raises]["failed"] == stats[exits]["failed"] == 2 and stats["pid"]["failed"] == 0
    write_report(run, tmp_path / "c", plots=False)
    rows = (tmp_path / "c" / "runs.csv").read_text()
    assert rows.count("the user's law broke") == 2  # listed with their message


def test_the_command_exits_0_past_a_controller_that_raises_or_exits(tmp_path, monkeypatch, capsys):
    from cobot_uk.cli.campaign import main

    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.chdir(tmp_path)
    raises, exits = _failing_laws(tmp_path)
    out = tmp_path / "c"
    code = main(["--robot", "joint_module", "--controller", f"{raises},{exits},pid", "--samples",
                 "2", "--duration", "0.2", "--backend", "serial", "--no-plots", "--out",
                 str(out)])  # fmt: skip
    assert code == 0
    err = capsys.readouterr().err
    assert err.count("(failed: controller 'raises' on 'joint_module' failed at") == 2
    assert err.count("(failed: controller 'exits' on 'joint_module' failed at") == 2
    stats = json.loads((out / "summary.json").read_text())
    assert {c: stats["controllers"][c]["failed"] for c in (raises, exits, "pid")} == {
        raises: 2, exits: 2, "pid": 0}  # fmt: skip


FACTORY_LAWS = '''"""A user's controllers made by type() in a factory (written by the test)."""
from cobot_uk.controllers.pid import PIDController as PID


def _make(name, t0):
    def compute(self, state, t, task):  # a closure: the class's module is abc's (ABCMeta)
        if t >= t0:
            raise ValueError(f"{name} broke")
        return PID.compute(self, state, t, task)

    return type(name, (PID,), {"name": name.lower(), "compute": compute})


for _name, _t0 in (("Late", 0.1), ("Early", 0.0)):
    globals()[_name] = _make(_name, _t0)
'''


@pytest.mark.parametrize("engine", ["serial", "process"])
def test_a_controller_made_by_type_in_a_factory_is_the_users_a_failed_run(
    engine, tmp_path, monkeypatch
):
    import importlib

    from cobot_uk.errors import is_users, users_files

    module = f"userlab_factory_{engine}"  # (one module a test: no other test's file imported)
    (tmp_path / f"{module}.py").write_text(FACTORY_LAWS)
    monkeypatch.syspath_prepend(str(tmp_path))
    made = importlib.import_module(module).Late
    assert made.__module__ == "abc"  # not its own module's: type() under ABCMeta
    assert is_users(made)
    assert users_files(made) == {str((tmp_path / f"{module}.py").resolve())}
    late, early = f"{module}:Late", f"{module}:Early"
    spec = _spec(controllers=(late, early, "pid"), samples=1, duration_s=0.2)
    run = run_robustness(spec, tmp_path / "c", engine=engine, workers=2)
    assert run.complete and run.ran_now == 3
    by = {r["controller"]: r for r in run.records}
    assert by["pid"]["completed"]
    for name, steps in ((late, 100), (early, 0)):
        assert not by[name]["completed"] and by[name]["raised"] == "ValueError"
        assert by[name]["steps"] == steps
        assert f"{module}.py:8 in compute" in by[name]["message"], by[name]["message"]


SYSTEM_FAULTS = '''"""A user's controller that meets the system failing (written by the test)."""
import errno
import os

from cobot_uk.controllers.pid import PIDController as PID


class Faults(PID):
    name = "faults"
    error = None

    def compute(self, state, t, task):
        if t > 0.05:
            raise {error}
        return super().compute(state, t, task)
'''


@pytest.mark.parametrize(
    ("error", "said"),
    [("MemoryError('Unable to allocate 8 GiB')", "out of memory (MemoryError: Unable to allocate"),
     ("OSError(errno.EMFILE, os.strerror(errno.EMFILE))", "Too many open files")],
    ids=["MemoryError", "OSError-EMFILE"],
)  # fmt: skip
def test_the_system_failing_under_a_users_controller_stops_the_campaign_recording_no_failed_run(
    error, said, tmp_path, monkeypatch, capsys, request
):
    from cobot_uk.cli.campaign import main

    module = f"userlab_{request.node.callspec.id.replace('-', '_')}"
    (tmp_path / f"{module}.py").write_text(SYSTEM_FAULTS.format(error=error))
    monkeypatch.syspath_prepend(str(tmp_path))
    out = tmp_path / "c"
    code = main(["--robot", "joint_module", "--controller", f"pid,{module}:Faults", "--samples",
                 "2", "--duration", "0.2", "--backend", "serial", "--no-plots", "--out",
                 str(out)])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 1, err
    (line,) = [x for x in err.splitlines() if x.startswith("error:")]
    assert said in line and "finished runs are kept" in line and "to resume" in line, line
    records = RunStore(out).records()
    assert records and all(r["controller"] == "pid" and r["completed"] for r in records)


def test_a_built_in_controller_raising_is_a_package_bug_not_a_failed_run(
    tmp_path, monkeypatch, capsys
):
    from cobot_uk.cli.campaign import main
    from cobot_uk.controllers.pid import PIDController

    compute = PIDController.compute

    def broken(self, state, t, task):  # a bug in the package's own controller
        if t > 0.05:
            raise ZeroDivisionError("a bug of the package")
        return compute(self, state, t, task)

    monkeypatch.setattr(PIDController, "compute", broken)
    monkeypatch.setenv("COBOT_UK_COMPILED", "0")  # (its Python compute is the one run)
    out = tmp_path / "c"
    code = main(["--robot", "joint_module", "--controller", "pid", "--samples", "2",
                 "--duration", "0.2", "--backend", "serial", "--no-plots", "--out",
                 str(out)])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 1, err
    (line,) = [x for x in err.splitlines() if x.startswith("error:")]
    assert (
        "controller 'pid': cobot_uk's own code failed (ZeroDivisionError: a bug of the package"
        in line
    )
    assert "please report it" in line and "finished runs are kept" in line, line
    assert "Traceback" not in err
    assert not [r for r in RunStore(out).records() if not r["completed"]]  # none recorded failed


@pytest.mark.slow
def test_a_campaign_killed_with_sigkill_leaves_no_worker_running(tmp_path):
    pytest.importorskip("psutil")
    cmd = [sys.executable, str(ROOT / "scripts" / "campaign.py"), "--robot", "joint_module",
           "--controller", "pid,ctc", "--samples", "8", "--duration", "2", "--backend",
           "process", "--workers", "2", "--no-plots", "--out", str(tmp_path / "c")]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True,
                            env=env, start_new_session=True)  # fmt: skip
    try:
        for line in proc.stderr:  # the first finished run: the workers are up and working
            if line.startswith("[1/"):
                break
        children, alive = kill_and_wait_for_children(proc)
        assert len(children) >= 2  # the workers (and multiprocessing's resource tracker)
        assert not alive, f"left running 5 s after the campaign was killed: {alive}"
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)  # (whatever is left of its group)


def test_a_full_disk_fails_the_campaign_saying_where_its_finished_runs_are(
    tmp_path, monkeypatch, capsys
):
    import errno

    from cobot_uk.cli.campaign import main

    append, calls = RunStore.append, []

    def full(self, record):  # the disk fills after two runs
        calls.append(record["key"])
        if len(calls) > 2:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self.path))
        append(self, record)

    monkeypatch.setattr(RunStore, "append", full)
    out = tmp_path / "c"
    flags = ["--robot", "joint_module", "--controller", "pid", "--samples", "4", "--duration",
             "0.2", "--backend", "serial", "--no-plots", "--out", str(out)]  # fmt: skip
    assert main(flags) == 1
    (line,) = [x for x in capsys.readouterr().err.splitlines() if x.startswith("error:")]
    assert "No space left on device" in line and f"the 2 finished runs are kept in {out}" in line
    assert "run the same command to resume" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c"]  # no lock left
    monkeypatch.undo()  # room again: the same command resumes, redoing nothing that finished
    assert main(flags) == 0
    assert "resuming: 2 already done" in capsys.readouterr().out


ODD_GAINS = '''"""Controllers of the user's whose gains JSON cannot hold (written by the test)."""
import enum
from dataclasses import dataclass, field
from pathlib import Path

from cobot_uk.controllers.pid import PIDController, PIDGains


class Mode(enum.Enum):
    FAST = "fast"


@dataclass(frozen=True)
class EnumGains(PIDGains):
    mode: Mode = Mode.FAST


@dataclass(frozen=True)
class PathGains(PIDGains):
    table: Path = Path("/tmp/table.csv")


@dataclass(frozen=True)
class CallableGains(PIDGains):
    schedule: dict = field(default_factory=lambda: {"kp": [1.0, abs]})


class WithEnum(PIDController):
    Gains = EnumGains


class WithPath(PIDController):
    Gains = PathGains


class WithCallable(PIDController):
    Gains = CallableGains
'''


@pytest.mark.parametrize(("name", "expected"), [
    ("WithEnum", "its gain mode is a Mode (<Mode.FAST: 'fast'>)"),
    ("WithPath", "its gain table is a PosixPath (PosixPath('/tmp/table.csv'))"),
    ("WithCallable", "its gain schedule.kp[1] is a builtin_function_or_method (<built-in"),
])  # fmt: skip
def test_gains_json_cannot_hold_are_refused_naming_the_gain_before_any_run(
    name, expected, tmp_path, monkeypatch
):
    monkeypatch.syspath_prepend(str(tmp_path))
    (tmp_path / "userlab_odd.py").write_text(ODD_GAINS)
    spec = _spec(controllers=("pid", f"userlab_odd:{name}"), samples=2, duration_s=0.2)
    with pytest.raises(ScenarioError, match="a run records the gains it ran with as JSON") as err:
        run_robustness(spec, tmp_path / "c", engine="serial")
    assert str(err.value).startswith(f"controller 'userlab_odd:{name}': {expected}")
    assert not (tmp_path / "c").exists()  # refused before the folder, not after the runs


def test_the_memory_check_after_planning_does_not_count_the_plan_twice(monkeypatch):
    from cobot_uk.campaigns import size
    from cobot_uk.campaigns.size import RunCost, check, estimate

    costs = [RunCost(1000, 10**6, 10**4, 0.1)] * 200_000
    made = estimate(costs, 100_000, 2, workers=4, planned=True)
    assert made.resident_bytes == size.parent_bytes(200_000) > 0
    # MemAvailable, read with the plan held: less than the plan and the workers, but enough
    # for the workers' share
    monkeypatch.setattr(size, "available_memory",
                        lambda: made.memory_bytes - made.resident_bytes / 2)  # fmt: skip
    check(made, None)  # not refused
    with pytest.raises(InvalidParameterError, match="of memory"):
        check(estimate(costs, 100_000, 2, workers=4), None)  # before planning: all of it counts


def test_the_time_and_disk_estimate_sum_each_new_runs_own_cost():
    from cobot_uk.campaigns.size import (
        PLAN_SECONDS_PER_RUN,
        WORKER_START_SECONDS,
        RunCost,
        estimate,
    )

    fast, slow = RunCost(1000, 10**6, 4000, 0.1), RunCost(1000, 10**6, 1000, 1.0)  # disk: fast's
    costs = [fast, slow] * 10  # 10 plants x a compiled built-in and a Python-path law
    size = estimate(costs, 10, 2, workers=2, new_costs=costs)
    assert size.seconds == pytest.approx(
        20 * PLAN_SECONDS_PER_RUN + WORKER_START_SECONDS + 10 * (0.1 + 1.0) / 2
    )  # not 20 runs at the slowest's 1.0 s
    assert size.disk_bytes >= 10 * (4000 + 1000)  # each run's own record, not the slowest's
    only_fast = estimate(costs, 10, 2, workers=2, new_costs=[fast] * 10)  # the rest done
    assert only_fast.new == 10 and only_fast.seconds < size.seconds - 4


def test_a_long_plan_is_said_before_any_plant_is_drawn(monkeypatch, capsys):
    from cobot_uk.campaigns import size

    monkeypatch.setattr(size, "available_memory", lambda: None)
    assert size.check_plan(1_000_000, 2) == pytest.approx(2e6 * size.PLAN_SECONDS_PER_RUN)
    err = capsys.readouterr().err
    assert "planning campaign.samples = 1000000: 1000000 plants x 2 controllers" in err
    assert "before the first run" in err and err.count("\n") == 1
    size.check_plan(10, 2)  # a short one: nothing said
    assert capsys.readouterr().err == ""
