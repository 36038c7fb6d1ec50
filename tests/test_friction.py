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


def _eq_9_10(p, v, a, reversal=True):
    """Eqs. 9-10 written out by hand (exact sign, smoothing 0)."""
    sg = float(np.sign(v))
    level = p.f_c + (p.f_s - p.f_c) * np.exp(-((v / p.qdot_s) ** 2))
    t = level * sg + p.f_v * v
    if reversal and a is not None:
        s = sg * float(np.sign(a)) * p.f_s + p.f_c * p.l
        w = a * p.qdot_s * (p.k * float(np.sign(a)) + p.b * sg)
        if w > 0:
            t -= s * np.exp(-min(v * v / w, 50.0))
    return t


@pytest.mark.parametrize("reversal", [True, False])
def test_stribeck_is_eqs_9_10_by_hand(params, reversal):
    """Every term and factor: Coulomb, static, Stribeck speed, viscous, and the reversal term's
    s and v with their coefficients l, k, b (chosen distinct so none can stand in for another)."""
    from dataclasses import replace

    p = replace(params[0], smoothing=0.0, l=0.3, k=1.7, b=0.6)
    model = StribeckFriction([p], velocity_reversal=reversal)
    for v, a in itertools.product([-0.4, -0.06, -0.01, 0.0, 0.003, 0.03, 0.09, 0.7], [
        -3.0, -0.2, 0.0, 0.5, 4.0, None,
    ]):  # fmt: skip
        got = model.torque(np.array([v]), None if a is None else np.array([a]))[0]
        assert got == pytest.approx(_eq_9_10(p, v, a, reversal), rel=1e-12, abs=1e-12), (v, a)
        if a is not None:
            expected = _eq_9_10(p, v, None) - _eq_9_10(p, v, a)
            assert model.reversal(np.array([v]), np.array([a]))[0] == pytest.approx(
                expected, rel=1e-12, abs=1e-12
            )


def test_smoothing_replaces_the_sign_by_tanh(params):
    from dataclasses import replace

    p = replace(params[0], smoothing=0.02)
    cv = CoulombViscousFriction([p])
    st = StribeckFriction([p], velocity_reversal=False)
    for v in (-0.5, -0.01, 0.0, 0.004, 0.03, 0.5):
        th = np.tanh(v / 0.02)
        assert cv.torque(np.array([v]))[0] == pytest.approx(p.f_v * v + p.f_c * th, abs=1e-12)
        level = p.f_c + (p.f_s - p.f_c) * np.exp(-((v / p.qdot_s) ** 2))
        assert st.torque(np.array([v]))[0] == pytest.approx(level * th + p.f_v * v, abs=1e-12)
        dth = (1 - th**2) / 0.02
        assert cv.slope(np.array([v]))[0] == pytest.approx(p.f_v + p.f_c * dth, rel=1e-12)
    # far beyond the smoothing width the exact sign is used (and its slope is 0)
    assert cv.torque(np.array([1.0]))[0] == p.f_v + p.f_c
    assert cv.slope(np.array([1.0]))[0] == p.f_v


def test_viscous_friction_has_no_coulomb_part(params):
    model = make_friction("viscous", params)
    assert model.torque(np.array([0.4]))[0] == pytest.approx(params[0].f_v * 0.4)
    assert model.f_c[0] == 0.0 and params[0].f_c > 0  # the params themselves are untouched


def test_reversal_exponent_is_clipped_at_exp_clip(params):
    """Far from a reversal the factor is exactly exp(-EXP_CLIP), not smaller."""
    from cobot_uk.actuators.friction import EXP_CLIP

    p = params[0]
    model = StribeckFriction([p])
    assert model.velocity_reversal  # the default
    v, a = 3.0, 0.01  # qdot^2 / v = 9 / (0.01 * qdot_s * (k + b)) >> 50
    s = p.f_s + p.f_c * p.l
    assert EXP_CLIP == 50.0
    assert model.reversal(np.array([v]), np.array([a]))[0] == pytest.approx(
        s * np.exp(-50.0), rel=1e-12
    )


def test_friction_base_class_is_abstract(params):
    from cobot_uk.actuators import FrictionModel

    with pytest.raises(TypeError, match="abstract"):
        FrictionModel(params)


def test_exact_sign_has_the_slope_of_the_smooth_part(params):
    """smoothing = 0: d sgn / d qdot is taken as 0, so the slopes are f_v and the Stribeck
    level's derivative."""
    from dataclasses import replace

    p = replace(params[0], smoothing=0.0)
    for v in (-0.3, 0.04, 2.0):
        assert CoulombViscousFriction([p]).slope(np.array([v]))[0] == p.f_v
        dlevel = (p.f_s - p.f_c) * np.exp(-((v / p.qdot_s) ** 2)) * (-2 * v / p.qdot_s**2)
        assert StribeckFriction([p]).slope(np.array([v]))[0] == pytest.approx(
            dlevel * np.sign(v) + p.f_v, rel=1e-12
        )
