"""Fronts: the same search for every controller, stored and read back, drawn and tabled."""

from dataclasses import replace

import numpy as np
import pytest

from cobot_uk.errors import InvalidParameterError, ScenarioError
from cobot_uk.paper import fronts as report
from cobot_uk.scenario.defaults import default_scenario
from cobot_uk.tuning.fronts import Evaluation, Front, search_fronts


@pytest.fixture(scope="module")
def searched():
    sc = default_scenario("joint_module", "step")
    sc = replace(sc, task=replace(sc.task, duration_s=0.3))
    return search_fronts(sc, ["ctc", "pid"], budget=6, population=3, duration_s=0.3,
                         engine="serial")  # fmt: skip


def test_every_controller_gets_the_same_budget_starting_at_its_default(searched):
    from cobot_uk.tuning.space import space_for

    for c, f in searched.items():
        assert len(f.evaluations) == 6 and f.meta["budget"] == 6
        assert set(f.evaluations[0].gains) == {p.name for p in space_for(c)}
        for ev in f.evaluations:  # inside the search space
            for p in space_for(c):
                assert p.low * (1 - 1e-3) <= ev.gains[p.name] <= p.high * (1 + 1e-3)
    assert searched["ctc"].evaluations[0].gains == {"kp": 400.0, "kd": 40.0}  # the default


def test_a_front_is_non_dominated_and_sorted(searched):
    pts = searched["pid"].front()
    assert np.all(np.diff(pts[:, 1]) >= 0)  # sorted by TV
    assert np.all(np.diff(pts[:, 0]) <= 0)  # more TV buys less error along a front
    allv = searched["pid"].values()[:, [0, 2]]
    for p in allv[np.all(np.isfinite(allv), axis=1)]:
        assert np.any(np.all(pts <= p + 1e-15, axis=1))


def test_front_set_round_trips_and_reports(searched, tmp_path):
    tuned = {"paper_step": {c: f.evaluations[0] for c, f in searched.items()}}
    fs = report.FrontSet({"paper_step": searched}, tuned, {"tuned_on": "paper_step"})
    path = fs.save(tmp_path / "f" / "fronts.json")
    back = report.FrontSet.load(path)
    np.testing.assert_array_equal(back.front("paper_step", "pid"), fs.front("paper_step", "pid"))
    assert back.tuned["paper_step"]["ctc"] == tuned["paper_step"]["ctc"]
    md = report.table(back, ["ctc", "pid"])
    assert "| ctc |" in md and "| pid |" in md
    png = report.figure(back, "paper_step", tmp_path / "f.png", ["ctc", "pid"])
    assert png.stat().st_size > 10_000
    with pytest.raises(ScenarioError, match="no front of 'smc'"):
        back.front("paper_step", "smc")
    with pytest.raises(ScenarioError, match="fronts file not found"):
        report.FrontSet.load(tmp_path / "nope.json")


def test_diverged_runs_are_never_on_a_front():
    evs = (Evaluation({}, (1.0, 1.0, 1.0), True), Evaluation({}, (np.nan,) * 3, False))
    assert Front("x", "s", evs).front().tolist() == [[1.0, 1.0]]


def test_bad_budget():
    sc = default_scenario("joint_module", "step")
    with pytest.raises(InvalidParameterError, match="budget must be >= 1"):
        search_fronts(sc, ["ctc"], budget=0)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--budget", "0", "--controller", "ctc"], "--budget must be >= 1, got 0"),
        (["--population", "1"], "--population must be >= 2, got 1"),
        (["--controller", "pdi"], "unknown controller 'pdi'"),
        (["--replot", "--out", "/nonexistent/fronts"], "fronts file not found"),
    ],
)
def test_fronts_cli_rejects_bad_input_before_any_run(argv, message, capsys):
    from cobot_uk.cli.fronts import main

    try:
        status = main(argv)
    except SystemExit as exc:  # argparse's own errors exit 2 as well
        status = exc.code
    assert status == 2
    captured = capsys.readouterr()
    assert message in captured.err and "searching" not in captured.out
