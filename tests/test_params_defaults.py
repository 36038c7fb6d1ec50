"""Joint-module parameters: frozen values, documented defaults, exact derived quantities and
the limits of their checks."""

import math
from dataclasses import FrozenInstanceError, replace

import pytest

from cobot_uk.actuators.params import (
    CurrentLoopParams,
    EncoderParams,
    FrictionParams,
    module_from_mapping,
)
from cobot_uk.errors import InvalidParameterError, ScenarioError


def test_parameters_are_frozen(module):
    for obj, name in (
        (module, "name"), (module.motor, "R"), (module.reducer, "ratio"),
        (module.friction, "f_c"), (module.current_loop, "rate_hz"), (module.encoder, "bits"),
    ):  # fmt: skip
        with pytest.raises(FrozenInstanceError):
            setattr(obj, name, getattr(obj, name))


def test_defaults():
    f = FrictionParams(f_c=1.0, f_s=2.0, f_v=0.5, qdot_s=0.1)
    assert (f.l, f.k, f.b, f.smoothing) == (0.1, 1.0, 0.5, 1e-3)
    assert (CurrentLoopParams().bandwidth_hz, CurrentLoopParams().rate_hz) == (1000.0, 10000.0)
    assert (EncoderParams().bits, EncoderParams().velocity_filter_hz) == (17, 500.0)


def test_derived_quantities(module):
    m = module.motor
    assert m.v_max == m.V_bus / math.sqrt(3.0)
    assert m.psi_f == m.k_t / (1.5 * m.pole_pairs)
    assert module.with_deviation() == module  # every scale defaults to 1


def test_bandwidth_may_reach_a_fifth_of_the_rate():
    assert CurrentLoopParams(bandwidth_hz=2000.0, rate_hz=10000.0).bandwidth_hz == 2000.0
    with pytest.raises(InvalidParameterError, match=r"rate_hz / 5 = 2000 Hz for a sampled"):
        CurrentLoopParams(bandwidth_hz=2000.5, rate_hz=10000.0)
    with pytest.raises(InvalidParameterError, match=r"rate_hz / 5 = 1000 Hz"):
        CurrentLoopParams(bandwidth_hz=1500.0, rate_hz=5000.0)


def test_encoder_bits_up_to_40():
    assert EncoderParams(bits=40).bits == 40
    with pytest.raises(InvalidParameterError, match=r"encoder\.bits must be <= 40, got 41"):
        EncoderParams(bits=41)


@pytest.mark.parametrize("part", ["motor", "reducer", "friction"])
def test_every_part_of_a_module_table_is_required(module, part):
    from dataclasses import asdict

    table = {
        "motor": asdict(module.motor),
        "reducer": asdict(module.reducer),
        "friction": asdict(module.friction),
    }
    assert module_from_mapping("m", dict(table)).motor == module.motor
    del table[part]
    with pytest.raises(ScenarioError, match=f"modules\\.m is missing the table '{part}'"):
        module_from_mapping("m", table)


def test_deviation_keeps_what_it_does_not_scale(module):
    d = module.with_deviation(k_t_scale=1.1, inertia_scale=1.2, friction_scale=1.3)
    assert d.motor == replace(module.motor, k_t=module.motor.k_t * 1.1,
                              J_rotor=module.motor.J_rotor * 1.2)  # fmt: skip
    assert d.reducer == replace(module.reducer, J_input=module.reducer.J_input * 1.2)
    assert (d.name, d.current_loop, d.encoder) == (module.name, module.current_loop, module.encoder)
