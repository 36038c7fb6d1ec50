from dataclasses import replace

import pytest

from cobot_uk.actuators import load_module, load_modules
from cobot_uk.actuators.params import module_from_mapping
from cobot_uk.errors import InvalidParameterError, ScenarioError, UnknownNameError


def test_reference_module_values_and_derived_quantities(module):
    # values of docs/joint_module_sources.md
    assert module.motor.R == 0.318 and module.reducer.ratio == 100.0
    assert module.motor.psi_f == pytest.approx(0.078 / 9.0)
    assert module.reflected_inertia == pytest.approx(100.0**2 * (3.38e-5 + 0.79e-5))
    # eta N k_t i_max stays within the reducer's 54 N m peak
    assert module.torque_limit == pytest.approx(0.8 * 100 * 0.078 * 8.5)
    assert module.torque_limit <= module.reducer.peak_torque


@pytest.mark.parametrize(
    ("part", "field", "value", "message"),
    [
        ("motor", "L", -1e-4, "motor.L must be > 0"),
        ("motor", "R", 0.0, "motor.R must be > 0"),
        ("motor", "i_max", float("nan"), "motor.i_max must be finite"),
        ("reducer", "ratio", 0.0, "reducer.ratio must be > 0"),
        ("reducer", "efficiency", 1.2, "reducer.efficiency must be in (0.0, 1.0]"),
        ("friction", "f_c", -1.0, "friction.f_c must be >= 0"),
        ("friction", "qdot_s", 0.0, "friction.qdot_s must be > 0"),
    ],
)
def test_physically_impossible_values_are_rejected(module, part, field, value, message):
    with pytest.raises(
        InvalidParameterError, match=message.replace("(", r"\(").replace(")", r"\)")
    ):
        replace(getattr(module, part), **{field: value})


def test_wrong_type_is_rejected(module):
    with pytest.raises(
        InvalidParameterError, match=r"motor\.pole_pairs must be a positive integer"
    ):
        replace(module.motor, pole_pairs=6.5)
    with pytest.raises(InvalidParameterError, match=r"motor\.R must be a real number"):
        replace(module.motor, R="0.3")


def test_unknown_key_lists_the_valid_ones():
    data = {
        "motor": {"R": 1.0, "resistance": 2.0},
        "reducer": {},
        "friction": {},
    }
    with pytest.raises(ScenarioError, match=r"unknown key\(s\) 'resistance'.*allowed: .*L.*R"):
        module_from_mapping("x", data)


def test_unknown_module_name():
    with pytest.raises(UnknownNameError, match="unknown joint module 'nope'; available: "):
        load_module("nope")


def test_data_file_loads_every_module():
    modules = load_modules()
    assert "tbm6025_csf17" in modules
    for m in modules.values():
        assert m.torque_limit > 0


def test_current_loop_bandwidth_must_fit_its_rate(module):
    with pytest.raises(InvalidParameterError, match="bandwidth_hz must be <= rate_hz / 5"):
        replace(module.current_loop, bandwidth_hz=5000.0)
