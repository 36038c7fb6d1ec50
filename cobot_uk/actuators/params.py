"""Joint-module parameters: motor, reducer, friction and current loop (SI units).

Each dataclass validates itself, so a module that is physically impossible (negative
inductance, zero ratio, efficiency above 1) cannot be built.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from cobot_uk import validation as v
from cobot_uk.data import models_dir
from cobot_uk.errors import InvalidParameterError, ScenarioError

MODELS_DIR = models_dir()  # the repository's models/ in a clone, else the installed copy's
DEFAULT_MODULES_FILE = MODELS_DIR / "joint_modules.toml"


# The largest value each module field may take [SI units]: orders of magnitude beyond the
# shipped catalogue (models/joint_modules.toml: frameless cobot motors and harmonic drives) and
# beyond industrial servo drives, so that only a typo or a unit slip is refused, and so that
# the derived quantities (reflected inertia N^2 (J_m + J_hd), joint torque constant eta N k_t)
# stay finite.
MAX_RATIO = 1e4  # reducer ratio N: harmonic drives 30-160, multi-stage gear trains a few 1000
MAX_INERTIA = 1.0  # rotor / wave-generator inertia [kg m^2] (a cobot rotor: 1e-6 to 1e-3)
MAX_K_T = 100.0  # torque constant [N m/A] (servo motors 0.01 to 10)
MAX_V_BUS = 1500.0  # DC bus [V] (cobots 24 to 48 V, industrial drives 600 to 800 V)
MAX_CURRENT = 1000.0  # current limit [A]
MAX_JOINT_TORQUE = 1e5  # reducer peak torque and joint friction [N m] (a heavy arm: 1e4)
MAX_MOTOR_DAMPING = 10.0  # rotor viscous damping, motor side [N m s/rad]
MAX_STRIBECK_SPEED = 100.0  # Stribeck velocity [rad/s] (typically 0.001 to 0.1)
MAX_POLE_PAIRS = 100


def _at_most(name: str, value: float, high: float) -> float:
    """``value`` (already checked finite and of its sign) if at most ``high``, else an error
    naming ``name`` and the range."""
    if value > high:
        raise InvalidParameterError(f"{name} must be at most {high:g}, got {value!r}")
    return value


@dataclass(frozen=True)
class MotorParams:
    """Surface-mounted PMSM, dq frame (paper eqs. 1-4 with L_d = L_q = L)."""

    R: float  # phase resistance [ohm]
    L: float  # d- and q-axis inductance [H]
    pole_pairs: int  # n_p [-]
    k_t: float  # torque constant 1.5 n_p Psi_f [N m / A]
    J_rotor: float  # rotor inertia, motor side [kg m^2]
    B_rotor: float  # rotor viscous damping, motor side [N m s / rad]
    V_bus: float  # DC bus voltage [V]
    i_max: float  # current limit [A]

    def __post_init__(self) -> None:
        v.positive("motor.R", self.R)
        v.positive("motor.L", self.L)
        # a servo motor's winding: ohms and millihenries; far beyond is a typo (and breaks the
        # discretised current loop)
        if self.R > 1e3 or self.L > 1.0:
            raise InvalidParameterError(
                f"motor.R = {self.R:g} ohm / motor.L = {self.L:g} H: a joint module's winding "
                "has R <= 1000 ohm and L <= 1 H"
            )
        v.positive_int("motor.pole_pairs", self.pole_pairs)
        if self.pole_pairs > MAX_POLE_PAIRS:
            raise InvalidParameterError(
                f"motor.pole_pairs must be at most {MAX_POLE_PAIRS}, got {self.pole_pairs}"
            )
        _at_most("motor.k_t", v.positive("motor.k_t", self.k_t), MAX_K_T)
        _at_most("motor.J_rotor", v.positive("motor.J_rotor", self.J_rotor), MAX_INERTIA)
        _at_most("motor.B_rotor", v.nonnegative("motor.B_rotor", self.B_rotor), MAX_MOTOR_DAMPING)
        _at_most("motor.V_bus", v.positive("motor.V_bus", self.V_bus), MAX_V_BUS)
        _at_most("motor.i_max", v.positive("motor.i_max", self.i_max), MAX_CURRENT)

    @property
    def psi_f(self) -> float:
        """Permanent-magnet flux linkage Psi_f = k_t / (1.5 n_p) [Wb] (eq. 4)."""
        return self.k_t / (1.5 * self.pole_pairs)

    @property
    def v_max(self) -> float:
        """Largest dq voltage vector magnitude, V_bus / sqrt(3) (space-vector modulation) [V]."""
        return self.V_bus / math.sqrt(3.0)


@dataclass(frozen=True)
class ReducerParams:
    """Harmonic drive (eqs. 6-7, read as upsilon = ratio N, varsigma = efficiency eta)."""

    ratio: float  # N [-]
    efficiency: float  # eta in (0, 1]
    J_input: float  # wave-generator inertia, motor side [kg m^2]
    peak_torque: float  # repeated peak output torque [N m]

    def __post_init__(self) -> None:
        _at_most("reducer.ratio", v.positive("reducer.ratio", self.ratio), MAX_RATIO)
        v.in_range("reducer.efficiency", self.efficiency, 0.0, 1.0, low_open=True)
        _at_most("reducer.J_input", v.nonnegative("reducer.J_input", self.J_input), MAX_INERTIA)
        _at_most(
            "reducer.peak_torque",
            v.positive("reducer.peak_torque", self.peak_torque),
            MAX_JOINT_TORQUE,
        )


@dataclass(frozen=True)
class FrictionParams:
    """Joint-side friction coefficients (eqs. 8-10)."""

    f_c: float  # Coulomb [N m]
    f_s: float  # static [N m]
    f_v: float  # viscous [N m s / rad]
    qdot_s: float  # Stribeck velocity [rad / s]
    l: float = 0.1  # eq. 10 coefficient on f_c in s [-]  # noqa: E741
    k: float = 1.0  # eq. 10 coefficient on sgn(qddot) in v [-]
    b: float = 0.5  # eq. 10 coefficient on sgn(qdot) in v [-]
    smoothing: float = 1e-3  # velocity below which sgn(qdot) is replaced by tanh [rad / s]

    def __post_init__(self) -> None:
        _at_most("friction.f_c", v.nonnegative("friction.f_c", self.f_c), MAX_JOINT_TORQUE)
        _at_most("friction.f_s", v.nonnegative("friction.f_s", self.f_s), MAX_JOINT_TORQUE)
        _at_most("friction.f_v", v.nonnegative("friction.f_v", self.f_v), MAX_JOINT_TORQUE)
        _at_most("friction.qdot_s", v.positive("friction.qdot_s", self.qdot_s), MAX_STRIBECK_SPEED)
        v.real("friction.l", self.l)
        v.real("friction.k", self.k)
        v.real("friction.b", self.b)
        v.nonnegative("friction.smoothing", self.smoothing)


@dataclass(frozen=True)
class CurrentLoopParams:
    """Field-oriented current control: PI loops on i_d and i_q."""

    bandwidth_hz: float = 1000.0  # closed-loop bandwidth of each PI loop [Hz]
    rate_hz: float = 10000.0  # sampling rate of the current loop [Hz]

    def __post_init__(self) -> None:
        v.positive("current_loop.bandwidth_hz", self.bandwidth_hz)
        v.positive("current_loop.rate_hz", self.rate_hz)
        if self.bandwidth_hz > self.rate_hz / 5.0:
            raise InvalidParameterError(
                f"current_loop.bandwidth_hz must be <= rate_hz / 5 = {self.rate_hz / 5.0:g} Hz "
                f"for a sampled PI loop, got {self.bandwidth_hz:g}"
            )


@dataclass(frozen=True)
class EncoderParams:
    """Position sensing: a motor-side encoder, velocity by filtered differencing."""

    bits: int = 17  # counts per motor revolution = 2^bits
    velocity_filter_hz: float = 500.0  # first-order low-pass on the differenced position [Hz]

    def __post_init__(self) -> None:
        v.positive_int("encoder.bits", self.bits)
        if self.bits > 40:
            raise InvalidParameterError(f"encoder.bits must be <= 40, got {self.bits}")
        v.positive("encoder.velocity_filter_hz", self.velocity_filter_hz)


@dataclass(frozen=True)
class JointModuleParams:
    """One joint module: PMSM under FOC, harmonic drive, friction."""

    name: str
    motor: MotorParams
    reducer: ReducerParams
    friction: FrictionParams
    current_loop: CurrentLoopParams = field(default_factory=CurrentLoopParams)
    encoder: EncoderParams = field(default_factory=EncoderParams)
    description: str = ""

    @property
    def reflected_inertia(self) -> float:
        """Rotor + wave-generator inertia seen at the joint, N^2 (J_m + J_hd) [kg m^2]."""
        return self.reducer.ratio**2 * (self.motor.J_rotor + self.reducer.J_input)

    @property
    def reflected_damping(self) -> float:
        """Rotor damping seen at the joint, N^2 B [N m s / rad]."""
        return self.reducer.ratio**2 * self.motor.B_rotor

    @property
    def joint_torque_constant(self) -> float:
        """Joint torque per ampere of q-axis current, eta N k_t [N m / A]."""
        return self.reducer.efficiency * self.reducer.ratio * self.motor.k_t

    @property
    def torque_limit(self) -> float:
        """Largest joint torque the module delivers: current limit and reducer peak [N m]."""
        return min(self.joint_torque_constant * self.motor.i_max, self.reducer.peak_torque)

    def with_deviation(
        self,
        *,
        k_t_scale: float = 1.0,
        inertia_scale: float = 1.0,
        friction_scale: float = 1.0,
    ) -> JointModuleParams:
        """A copy with the motor constant, rotor inertia and friction scaled (the plant's truth)."""
        for name, s in (
            ("k_t_scale", k_t_scale),
            ("inertia_scale", inertia_scale),
            ("friction_scale", friction_scale),
        ):
            v.positive(name, s)
        f = self.friction
        return replace(
            self,
            motor=replace(
                self.motor,
                k_t=self.motor.k_t * k_t_scale,
                J_rotor=self.motor.J_rotor * inertia_scale,
            ),
            reducer=replace(self.reducer, J_input=self.reducer.J_input * inertia_scale),
            friction=replace(
                f,
                f_c=f.f_c * friction_scale,
                f_s=f.f_s * friction_scale,
                f_v=f.f_v * friction_scale,
            ),
        )


def module_from_mapping(name: str, data: dict[str, Any]) -> JointModuleParams:
    """Build a :class:`JointModuleParams` from a TOML table ``[modules.NAME]``."""
    where = f"modules.{name}"
    v.check_keys(
        where, data, ["description", "motor", "reducer", "friction", "current_loop", "encoder"]
    )
    for part in ("motor", "reducer", "friction"):
        if part not in data:
            raise ScenarioError(f"{where} is missing the table {part!r}")
    return JointModuleParams(
        name=name,
        motor=v.from_table(MotorParams, data["motor"], f"{where}.motor"),
        reducer=v.from_table(ReducerParams, data["reducer"], f"{where}.reducer"),
        friction=v.from_table(FrictionParams, data["friction"], f"{where}.friction"),
        current_loop=v.from_table(
            CurrentLoopParams, data.get("current_loop", {}), f"{where}.current_loop"
        ),
        encoder=v.from_table(EncoderParams, data.get("encoder", {}), f"{where}.encoder"),
        description=str(data.get("description", "")),
    )


def load_modules(path: str | Path = DEFAULT_MODULES_FILE) -> dict[str, JointModuleParams]:
    """Read every module of a joint-module data file."""
    raw = v.read_toml(path, "joint-module")
    try:
        v.check_keys(str(path), raw, ["modules"])
        if not isinstance(raw.get("modules"), dict):
            raise ScenarioError("needs a table [modules.NAME] per module")
        return {name: module_from_mapping(name, table) for name, table in raw["modules"].items()}
    except (ScenarioError, InvalidParameterError) as exc:
        if str(exc).startswith(str(path)):
            raise
        raise type(exc)(f"{path}: {exc}") from exc


def module_library(
    modules_file: str | Path | None = None,
) -> tuple[dict[str, JointModuleParams], tuple[str, ...]]:
    """The modules a robot chooses from, and notes about them: the shipped ones
    (``models/joint_modules.toml``) and those of ``modules_file``, where a module of the user's
    file replaces a shipped one of the same name (each such name noted)."""
    library = load_modules()
    if modules_file is None or Path(modules_file).resolve() == DEFAULT_MODULES_FILE.resolve():
        return library, ()
    own = load_modules(modules_file)
    replaced = [name for name in own if name in library]
    notes = tuple(
        f"joint module {name!r} of {modules_file} replaces the shipped module of that name"
        for name in replaced
    )
    return {**library, **own}, notes


def load_module(name: str, path: str | Path = DEFAULT_MODULES_FILE) -> JointModuleParams:
    from cobot_uk.errors import UnknownNameError

    modules = load_modules(path)
    if name not in modules:
        raise UnknownNameError("joint module", name, list(modules))
    return modules[name]


# Scenario overrides of module parameters, ``[plant.modules]`` / ``[nominal.modules]``: each key
# is one field of the module (value for every joint, or a list with one per joint).
MODULE_FIELDS: dict[str, tuple[str, str]] = {
    "ratio": ("reducer", "ratio"),
    "efficiency": ("reducer", "efficiency"),
    "J_input": ("reducer", "J_input"),
    "peak_torque": ("reducer", "peak_torque"),
    "R": ("motor", "R"),
    "L": ("motor", "L"),
    "k_t": ("motor", "k_t"),
    "J_rotor": ("motor", "J_rotor"),
    "B_rotor": ("motor", "B_rotor"),
    "V_bus": ("motor", "V_bus"),
    "i_max": ("motor", "i_max"),
    "f_c": ("friction", "f_c"),
    "f_s": ("friction", "f_s"),
    "f_v": ("friction", "f_v"),
    "qdot_s": ("friction", "qdot_s"),
}
MODULE_FIELD_UNITS = {
    "ratio": "-", "efficiency": "-", "J_input": "kg m^2", "peak_torque": "N m", "R": "ohm",
    "L": "H", "k_t": "N m/A", "J_rotor": "kg m^2", "B_rotor": "N m s/rad", "V_bus": "V",
    "i_max": "A", "f_c": "N m", "f_s": "N m", "f_v": "N m s/rad", "qdot_s": "rad/s",
}  # fmt: skip


def check_module_overrides(where: str, table: Any) -> dict[str, float | tuple[float, ...]]:
    """A ``[plant.modules]``-style table checked for its keys and value types (not yet for
    the number of joints): every value a number or a list of numbers."""
    if not isinstance(table, dict):
        raise ScenarioError(f"{where} must be a table of module fields")
    v.check_keys(where, table, MODULE_FIELDS)
    out: dict[str, float | tuple[float, ...]] = {}
    for key, value in table.items():
        if isinstance(value, (list, tuple)):
            if not value:
                raise InvalidParameterError(f"{where}.{key} must not be an empty list")
            out[key] = tuple(v.real(f"{where}.{key}[{i}]", x) for i, x in enumerate(value))
        else:
            out[key] = v.real(f"{where}.{key}", value)
    return out


def apply_module_overrides(
    modules: tuple[JointModuleParams, ...] | list[JointModuleParams],
    overrides: dict[str, Any],
    where: str,
    joint_names: tuple[str, ...] | list[str],
) -> list[JointModuleParams]:
    """``modules`` with the fields of ``overrides`` replaced (absolute values in SI units, see
    :data:`MODULE_FIELDS`), each result validated; an error names ``where``, the key and the
    joint."""
    n = len(modules)
    per_joint: dict[str, tuple[float, ...]] = {}
    for key, value in overrides.items():
        if key not in MODULE_FIELDS:
            v.check_keys(where, {key: value}, MODULE_FIELDS)
        if isinstance(value, (list, tuple)):
            if len(value) != n:
                raise InvalidParameterError(
                    f"{where}.{key} must be one number or {n} (one per joint: "
                    f"{', '.join(joint_names)}), got {len(value)}"
                )
            per_joint[key] = tuple(value)
        else:
            per_joint[key] = (value,) * n
    out = []
    for j, module in enumerate(modules):
        parts = {"motor": {}, "reducer": {}, "friction": {}}
        for key, values in per_joint.items():
            part, attr = MODULE_FIELDS[key]
            parts[part][attr] = values[j]
        label = f"{where} (joint {joint_names[j]!r}, module {module.name!r})"
        try:
            out.append(
                replace(
                    module,
                    motor=replace(module.motor, **parts["motor"]),
                    reducer=replace(module.reducer, **parts["reducer"]),
                    friction=replace(module.friction, **parts["friction"]),
                )
            )
        except InvalidParameterError as exc:
            raise InvalidParameterError(f"{label}: {exc}") from exc
    return out
