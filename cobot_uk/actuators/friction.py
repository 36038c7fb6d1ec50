"""Joint friction models (paper eqs. 8-10), vectorised over joints.

Sign convention: ``torque`` returns the friction torque T_f that *opposes* motion, as it appears
on the left of eq. 7 / eq. 11 (``M qddot + C qdot + G + T_f = tau``). Every value is finite for
every finite input, including ``qdot = 0`` and ``qddot = 0``.

``sgn(qdot)`` is the exact sign when ``smoothing = 0`` and ``tanh(qdot / smoothing)``
otherwise (a regularised sign, needed by a time-stepping plant).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence

import numba
import numpy as np

from cobot_uk.actuators.params import FrictionParams

# Largest exponent fed to exp() in the eq. 10 reversal term; keeps the term finite.
EXP_CLIP = 50.0


@numba.njit(cache=True, inline="always")
def _sign(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@numba.njit(cache=True, inline="always")
def _smooth_sign(x: float, width: float) -> tuple[float, float]:
    """(sgn or tanh(x / width), its derivative; 0 where the sign is exact)."""
    if width <= 0.0:
        return _sign(x), 0.0
    r = x / width
    if abs(r) > 20.0:
        return _sign(x), 0.0
    th = math.tanh(r)
    return th, (1.0 - th * th) / width


@numba.njit(cache=True)
def _coulomb_viscous(qdot, f_c, f_v, smoothing, torque, slope):
    for j in range(qdot.shape[0]):
        sg, dsg = _smooth_sign(qdot[j], smoothing[j])
        torque[j] = f_v[j] * qdot[j] + f_c[j] * sg
        slope[j] = f_v[j] + f_c[j] * dsg


@numba.njit(cache=True, inline="always")
def _reversal(qdot, qddot, f_c, f_s, qdot_s, l, k, b):  # noqa: E741
    sq, sa = _sign(qdot), _sign(qddot)
    s = sq * sa * f_s + f_c * l
    v = qddot * qdot_s * (k * sa + b * sq)
    if v <= 0.0:
        return 0.0
    return s * math.exp(-min(qdot * qdot / v, EXP_CLIP))


@numba.njit(cache=True)
def _stribeck(qdot, qddot, use_reversal, f_c, f_s, f_v, qdot_s, smoothing, l, k, b, torque, slope):  # noqa: E741
    for j in range(qdot.shape[0]):
        v = qdot[j]
        g = math.exp(-((v / qdot_s[j]) ** 2))
        level = f_c[j] + (f_s[j] - f_c[j]) * g
        dlevel = (f_s[j] - f_c[j]) * g * (-2.0 * v / qdot_s[j] ** 2)
        sg, dsg = _smooth_sign(v, smoothing[j])
        t = level * sg + f_v[j] * v
        if use_reversal:
            t -= _reversal(v, qddot[j], f_c[j], f_s[j], qdot_s[j], l[j], k[j], b[j])
        torque[j] = t
        slope[j] = dlevel * sg + level * dsg + f_v[j]


COULOMB_VISCOUS, STRIBECK = 0, 1  # the compiled forms (``FrictionModel.compiled_kind``)


@numba.njit(cache=True)
def evaluate_compiled(kind, p, use_reversal, qdot, qddot, torque, slope):  # pragma: no cover
    """:meth:`FrictionModel.evaluate` in compiled code: ``kind`` and ``p`` from
    :meth:`FrictionModel.compiled`, ``use_reversal`` the eq. 10 term (a known ``qddot``)."""
    if kind == COULOMB_VISCOUS:
        _coulomb_viscous(qdot, p[0], p[2], p[4], torque, slope)
    else:
        _stribeck(qdot, qddot, use_reversal, p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7],
                  torque, slope)  # fmt: skip


class FrictionModel(ABC):
    """Friction torque of ``n`` joints as a function of joint velocity (and acceleration).

    A model with a compiled form sets ``compiled_kind`` (the closed loop's fast path calls
    :func:`evaluate_compiled`); one without it runs the loop on its Python path.
    """

    compiled_kind: int | None = None

    def __init__(self, params: Sequence[FrictionParams]):
        self.params = tuple(params)
        p = self.params
        self.n = len(p)
        self.f_c = np.array([x.f_c for x in p])
        self.f_s = np.array([x.f_s for x in p])
        self.f_v = np.array([x.f_v for x in p])
        self.qdot_s = np.array([x.qdot_s for x in p])
        self.smoothing = np.array([x.smoothing for x in p])
        self._zeros = np.zeros(self.n)

    def compiled(self) -> tuple[int, np.ndarray, bool] | None:
        """``(kind, parameters (8, n), velocity reversal)`` for :func:`evaluate_compiled`, or
        ``None`` where the model has no compiled form (a subclass that redefines
        :meth:`evaluate` without setting its own ``compiled_kind``)."""
        if (self.compiled_kind is None or "evaluate" in vars(self)
                or "evaluate" in _own_methods(type(self), self._base)):  # fmt: skip
            return None
        z = np.zeros(self.n)
        rows = [getattr(self, name, z) for name in ("f_c", "f_s", "f_v", "qdot_s", "smoothing",
                                                   "l", "k", "b")]  # fmt: skip
        reversal = bool(getattr(self, "velocity_reversal", False))  # read now, as evaluate does
        return self.compiled_kind, np.ascontiguousarray(np.vstack(rows), dtype=float), reversal

    _base: type | None = None  # the class whose evaluate the compiled kind reproduces

    @abstractmethod
    def evaluate(
        self, qdot: np.ndarray, qddot: np.ndarray | None, torque: np.ndarray, slope: np.ndarray
    ) -> None:
        """Write T_f [N m] and dT_f/dqdot [N m s/rad] into ``torque`` and ``slope`` (n,).

        The slope is that of the velocity-dependent part; the acceleration-dependent reversal
        term of eq. 10 is excluded (a time-stepping plant applies it explicitly).
        """

    def _as_arrays(self, qdot, qddot):
        qdot = np.ascontiguousarray(np.broadcast_to(np.asarray(qdot, dtype=float), (self.n,)))
        if qddot is not None:
            qddot = np.ascontiguousarray(np.broadcast_to(np.asarray(qddot, dtype=float), (self.n,)))
        return qdot, qddot

    def torque(self, qdot: np.ndarray, qddot: np.ndarray | None = None) -> np.ndarray:
        """Friction torque T_f [N m], a new array of shape (n,)."""
        qdot, qddot = self._as_arrays(qdot, qddot)
        out, slope = np.empty(self.n), np.empty(self.n)
        self.evaluate(qdot, qddot, out, slope)
        return out

    def slope(self, qdot: np.ndarray) -> np.ndarray:
        """d T_f / d qdot of the velocity-dependent part [N m s / rad], a new array (n,)."""
        qdot, _ = self._as_arrays(qdot, None)
        out, slope = np.empty(self.n), np.empty(self.n)
        self.evaluate(qdot, None, out, slope)
        return slope


class CoulombViscousFriction(FrictionModel):
    """Eq. 8: ``T_f = f_v qdot + f_c sgn(qdot)``."""

    compiled_kind = COULOMB_VISCOUS

    def evaluate(self, qdot, qddot, torque, slope) -> None:
        _coulomb_viscous(qdot, self.f_c, self.f_v, self.smoothing, torque, slope)


class ViscousFriction(CoulombViscousFriction):
    """Eq. 8 without its Coulomb part: ``T_f = f_v qdot`` (a nominal model that leaves the
    Coulomb friction to the controller's robustness)."""

    def __init__(self, params: Sequence[FrictionParams]):
        super().__init__(params)
        self.f_c[:] = 0.0


class StribeckFriction(FrictionModel):
    """Eqs. 9-10, the enhanced Stribeck model with the velocity-reversal term ``f_g``.

    ``T_f = [f_c + (f_s - f_c) exp(-(qdot/qdot_s)^2)] sgn(qdot) + f_v qdot - f_g`` with
    ``f_g = s exp(-qdot^2 / v)``, ``s = sgn(qdot/qddot) f_s + f_c l``,
    ``v = qddot qdot_s (k sgn(qddot) + b sgn(qdot))``.

    Eq. 10 leaves cases undefined; this implementation defines them as follows:

    * ``sgn(qdot / qddot)`` is read as ``sgn(qdot) sgn(qddot)``, which is 0 when either is 0
      (so at ``qddot = 0`` there is no division by zero);
    * where ``v <= 0`` (which includes ``qddot = 0``) ``f_g = 0``: the limit of
      ``exp(-qdot^2 / v)`` as ``v -> 0+`` for ``qdot != 0``; the negative branch, where the
      exponential would grow without bound, is not a friction law and is excluded;
    * the exponent is clipped at ``EXP_CLIP``, so the factor is in ``(0, 1]`` and never
      overflows;
    * ``qddot = None`` (acceleration unknown) means ``f_g = 0``.

    Eq. 10 makes friction depend on acceleration, an algebraic loop inside one step; the plant
    breaks it by passing the acceleration of the previous step.
    """

    compiled_kind = STRIBECK

    def __init__(self, params: Sequence[FrictionParams], *, velocity_reversal: bool = True):
        super().__init__(params)
        self.l = np.array([x.l for x in self.params])
        self.k = np.array([x.k for x in self.params])
        self.b = np.array([x.b for x in self.params])
        self.velocity_reversal = bool(velocity_reversal)

    def evaluate(self, qdot, qddot, torque, slope) -> None:
        use = self.velocity_reversal and qddot is not None
        _stribeck(
            qdot, self._zeros if qddot is None else qddot, use,
            self.f_c, self.f_s, self.f_v, self.qdot_s, self.smoothing, self.l, self.k, self.b,
            torque, slope,
        )  # fmt: skip

    def reversal(self, qdot: np.ndarray, qddot: np.ndarray) -> np.ndarray:
        """The reversal term f_g of eq. 10 [N m], finite everywhere."""
        qdot, qddot = self._as_arrays(qdot, qddot)
        return np.array(
            [
                _reversal(
                    qdot[j],
                    qddot[j],
                    self.f_c[j],
                    self.f_s[j],
                    self.qdot_s[j],
                    self.l[j],
                    self.k[j],
                    self.b[j],
                )
                for j in range(self.n)
            ]
        )


def _own_methods(cls: type, base: type | None) -> set[str]:
    """Methods defined by ``cls`` or its bases below ``base`` (what a subclass changed)."""
    names: set[str] = set()
    for klass in cls.__mro__:
        if klass is base or klass is FrictionModel:
            break
        names |= set(vars(klass))
    return names


CoulombViscousFriction._base = CoulombViscousFriction
StribeckFriction._base = StribeckFriction

FRICTION_MODELS = {
    "viscous": ViscousFriction,
    "coulomb_viscous": CoulombViscousFriction,
    "stribeck": StribeckFriction,
}


def make_friction(kind: str, params: Sequence[FrictionParams], **kwargs) -> FrictionModel:
    """Build a friction model by name: ``viscous``, ``coulomb_viscous`` (eq. 8) or ``stribeck``
    (eqs. 9-10)."""
    from cobot_uk.errors import UnknownNameError

    if kind not in FRICTION_MODELS:
        raise UnknownNameError("friction model", kind, list(FRICTION_MODELS))
    return FRICTION_MODELS[kind](params, **kwargs)
