"""An exception quoted in a message: one line, one form, wherever it is quoted
(cobot_uk.errors.one_line)."""

from __future__ import annotations

import pytest

from cobot_uk.errors import ONE_LINE_CHARS, ControllerError, one_line

# several lines, longer than a message quotes
LONG = ValueError("the first line\n  and the second\n" + "x" * 400)
QUOTED = one_line(LONG)


def test_one_line_collapses_the_lines_and_cuts_a_long_message_with_a_marker():
    assert "\n" not in QUOTED and QUOTED.startswith("ValueError: the first line and the second x")
    assert QUOTED.endswith("...") and len(QUOTED) == len("ValueError: ") + ONE_LINE_CHARS
    assert one_line(ValueError("short")) == "ValueError: short"
    assert one_line(GeneratorExit()) == "GeneratorExit: (no message)"


def test_a_campaigns_failed_run_quotes_the_exception_as_the_runner_does():
    from types import SimpleNamespace

    from cobot_uk.experiments.campaign import failure_message

    message = failure_message(SimpleNamespace(name="mine"), LONG)
    assert message == f"controller 'mine' failed: {QUOTED}"


def test_an_error_nobody_foresaw_is_quoted_in_the_same_form(capsys):
    from cobot_uk.cli.common import _statuses

    def main(argv):
        raise LONG

    assert _statuses(main, []) == 1
    err = capsys.readouterr().err
    assert f"{QUOTED} (unexpected: raised at" in err and err.count("\n") == 1


@pytest.mark.parametrize("method", ["compute", "evaluate"])
def test_the_runner_quotes_a_controllers_and_a_constraints_exception_in_the_same_form(method):
    from cobot_uk.scenario import build_simulation, default_scenario

    sim = build_simulation(default_scenario("joint_module", "sine"), "ctc")
    log = sim.run(0.01)
    if method == "compute":
        exc = sim._failed(log, 5, "compute", LONG)
    else:
        sim.task_owner = "task.constraint 'mine'"
        exc = sim._task_failed(log, 5, LONG)
    assert isinstance(exc, ControllerError)
    assert f"its {method} raised {QUOTED}" in str(exc)
