import itertools

import numpy as np
import pytest

from cobot_uk.actuators import CoulombViscousFriction, StribeckFriction, make_friction
from cobot_uk.errors import UnknownNameError

GRID = [
    0.0,
    -0.0,
    1e-300,
    -1e-300,
    1e-9,
    -1e-9,
    1e-3,
    -1e-3,
    0.05,
    -0.05,
    1.0,
    -1.0,
    1e3,
    -1e3,
    1e12,
]


@pytest.fixture
def params(module):
    return [module.friction]


@pytest.mark.parametrize("kind", ["coulomb_viscous", "stribeck"])
@pytest.mark.parametrize("smoothing", [0.0, 1e-3])
def test_friction_is_finite_everywhere(params, kind, smoothing):
    from dataclasses import replace

    model = make_friction(kind, [replace(params[0], smoothing=smoothing)])
    for qd, qdd in itertools.product(GRID, [*GRID, None]):
        t = model.torque(np.array([qd]), None if qdd is None else np.array([qdd]))
        s = model.slope(np.array([qd]))
        assert np.all(np.isfinite(t)) and np.all(np.isfinite(s)), (qd, qdd)


def test_coulomb_viscous_is_eq_8_with_exact_sign(params):
    from dataclasses import replace

    p = replace(params[0], smoothing=0.0)
    model = CoulombViscousFriction([p])
    for v in (-2.0, -0.1, 0.0, 0.3, 5.0):
        assert model.torque(np.array([v]))[0] == pytest.approx(p.f_v * v + p.f_c * np.sign(v))


def test_stribeck_levels(params):
    from dataclasses import replace

    p = replace(params[0], smoothing=0.0)
    model = StribeckFriction([p], velocity_reversal=False)
    # just above zero speed: static level; far above the Stribeck speed: Coulomb + viscous
    assert model.torque(np.array([1e-9]))[0] == pytest.approx(p.f_s, rel=1e-6)
    v = 50 * p.qdot_s
    assert model.torque(np.array([v]))[0] == pytest.approx(p.f_c + p.f_v * v, rel=1e-9)
    assert model.torque(np.array([-v]))[0] == pytest.approx(-(p.f_c + p.f_v * v), rel=1e-9)


def test_reversal_term_defined_cases(params):
    p = params[0]
    model = StribeckFriction([p])
    # zero acceleration: v = 0 -> f_g = 0 (no division by zero)
    assert model.reversal(np.array([0.3]), np.array([0.0]))[0] == 0.0
    # v <= 0 branch excluded: b > k makes v negative for decelerating motion
    from dataclasses import replace

    neg = StribeckFriction([replace(p, k=0.2, b=1.0)])
    assert neg.reversal(np.array([0.3]), np.array([-1.0]))[0] == 0.0
    # at zero speed with v > 0: f_g = s = f_c l (sgn(qdot) = 0)
    assert model.reversal(np.array([0.0]), np.array([2.0]))[0] == pytest.approx(p.f_c * p.l)
    # bounded by |s| <= f_s + f_c |l|
    for qd, qdd in itertools.product(GRID, GRID):
        assert abs(model.reversal(np.array([qd]), np.array([qdd]))[0]) <= p.f_s + p.f_c * abs(p.l)


@pytest.mark.parametrize("kind", ["coulomb_viscous", "stribeck"])
def test_slope_is_the_derivative(params, kind):
    model = make_friction(kind, params)
    for v in (-0.3, -0.02, -0.0004, 0.0002, 0.01, 0.07, 0.8):
        h = 1e-7
        num = (model.torque(np.array([v + h]))[0] - model.torque(np.array([v - h]))[0]) / (2 * h)
        assert model.slope(np.array([v]))[0] == pytest.approx(num, rel=1e-4, abs=1e-6)


def test_vectorised_over_joints(params):
    model = make_friction("stribeck", params * 3)
    t = model.torque(np.array([-1.0, 0.0, 1.0]), np.array([1.0, 1.0, -1.0]))
    assert t.shape == (3,)


def test_unknown_friction_model(params):
    with pytest.raises(UnknownNameError, match="unknown friction model 'lugre'"):
        make_friction("lugre", params)
