"""From a scenario to a ready-to-run closed loop: truth, nominal model, task, controller."""

from __future__ import annotations

import contextlib
import inspect
import math
from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from cobot_uk import validation as v
from cobot_uk._mujoco import mujoco
from cobot_uk.actuators.friction import make_friction
from cobot_uk.actuators.joint_module import JointModuleActuator
from cobot_uk.actuators.params import apply_module_overrides
from cobot_uk.constraints.base import (
    Constraint,
    TaskSpaceConstraint,
    check_constraint,
    check_dimensions,
)
from cobot_uk.constraints.joint_trajectory import JointTrajectoryConstraint
from cobot_uk.controllers import ControllerContext, controller_class, make_controller
from cobot_uk.controllers.base import diagnostic_layout
from cobot_uk.dynamics.model import KinematicModel, NominalModel
from cobot_uk.errors import InvalidParameterError, ScenarioError
from cobot_uk.errors import short_repr as _short
from cobot_uk.imports import load_object, user_code
from cobot_uk.robots import RobotDescription, check_within_limits, load_robot
from cobot_uk.robots import urdf as urdf_tools
from cobot_uk.robots.custom import naming_urdf, urdf_robot
from cobot_uk.robots.description import check_frame
from cobot_uk.scenario.schema import Scenario, TaskSpec
from cobot_uk.scenario.tasks import make_task_constraint, task_ik
from cobot_uk.sensors.encoder import Encoders
from cobot_uk.simulation.measurement import TaskMeasurement
from cobot_uk.simulation.plant import MujocoPlant, build_mujoco
from cobot_uk.simulation.runner import Simulation, check_log_bytes, log_bytes
from cobot_uk.trajectories import MinimumJerkTrajectory, SineTrajectory, StepTrajectory
from cobot_uk.trajectories.base import Trajectory

# what a scenario's user sets a run's duration and its log's limit with (a refusal names them)
LOG_FIELDS = ("task.duration_s, --duration", "simulation.max_log_gb")


def _per_joint_deg(name: str, value, n: int) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.size == 1:
        arr = np.full(n, arr[0])
    if arr.shape != (n,):
        raise InvalidParameterError(f"{name} must be a number or {n} numbers, got {arr.size}")
    return np.deg2rad(arr)


def make_trajectory(task: TaskSpec, robot: RobotDescription) -> Trajectory:
    """The joint reference of a task, about the robot's home posture (a ``file`` task: the
    recorded one, checked against the arm)."""
    if task.kind == "file":
        from cobot_uk.scenario.recorded import joint_reference

        return joint_reference(task, robot)
    n, home = robot.n, robot.home
    if task.kind == "sine":
        amp = _per_joint_deg("task.amplitude_deg", task.amplitude_deg, n)
        period = np.broadcast_to(np.asarray(task.period_s, dtype=float), (n,))
        traj = SineTrajectory(home, amp, period)
        check_within_limits(robot, home + np.abs(amp), "sine peak (home + amplitude)")
        check_within_limits(robot, home - np.abs(amp), "sine trough (home - amplitude)")
        return traj
    step = _per_joint_deg("task.step_deg", task.step_deg, n)
    check_within_limits(robot, home + step, "step target (home + step)")
    if task.kind == "step":
        return StepTrajectory(home, home + step)
    return MinimumJerkTrajectory(home, home + step, task.move_s)


def initial_state(task: TaskSpec, robot: RobotDescription, traj: Trajectory) -> np.ndarray:
    offset = _per_joint_deg("task.initial_offset_deg", task.initial_offset_deg, robot.n)
    q0 = traj.evaluate(0.0).q.copy() + offset
    if task.kind == "step":  # the step starts from home: q_d(0) is already the target
        q0 = robot.home + offset
    check_within_limits(robot, q0, "initial (reference at t=0 + initial offset)")
    return q0


def split_kappa(controller: str, gains: dict[str, Any], default: float) -> float:
    """Remove and return a controller's own ``kappa`` (the joint-tracking constraint rate).

    Only controllers that follow the constraint itself (the ``uk-*`` family) may set it;
    for the others it would have no effect, so it is an error.
    """
    if "kappa" not in gains:
        return default
    if not controller_class(controller).follows_constraint:
        raise ScenarioError(
            f"controllers.{controller}: 'kappa' is the servo-constraint rate, used only by "
            "controllers that follow the constraint (uk-arc, uk-p1, uk-p1p2)"
        )
    return v.positive(f"controllers.{controller}.kappa", gains.pop("kappa"))


def resolve_robot(scenario: Scenario) -> RobotDescription:
    """The scenario's robot, with its home posture and end-effector frame overrides checked."""
    spec = scenario.robot
    if spec.urdf is not None:
        robot = urdf_robot(
            spec.urdf,
            modules=spec.modules,
            joints=spec.joints,
            fixed_joints=spec.fixed_joints,
            flange=spec.flange,
            modules_file=spec.modules_file,
            package_dirs=spec.package_dirs,
            name=spec.name,
        )
    else:
        robot = load_robot(spec.name, **spec.options)
    if spec.home is not None:
        if len(spec.home) != robot.n:
            raise InvalidParameterError(
                f"robot.home must have {robot.n} entries for {robot.name!r}, got {len(spec.home)}"
            )
        robot = replace(robot, home=np.array(spec.home))  # re-checked against the limits
    if spec.rated_payload_kg is not None:
        robot = replace(robot, rated_payload_kg=spec.rated_payload_kg)
    if spec.frame is not None:
        robot = replace(robot, ee_frame=check_frame(robot, spec.frame, "robot.frame"))
    return robot


def with_fixed_joints(scenario: Scenario, names: tuple[str, ...] | None,
                      flag: str = "--fixed-joints") -> Scenario:  # fmt: skip
    """``scenario`` with its URDF arm's ``robot.fixed_joints`` set to ``names`` (``None``:
    unchanged; ``()``: none frozen, the fingers driven too)."""
    if names is None:
        return scenario
    if scenario.robot.urdf is None:
        raise ScenarioError(
            f"{flag} goes with a URDF arm (--robot PATH.urdf, or robot.urdf in the scenario); "
            f"the frozen joints of {scenario.robot.name!r} are part of its data"
        )
    return replace(scenario, robot=replace(scenario.robot, fixed_joints=tuple(names)))


def check_payload(scenario: Scenario, robot: RobotDescription) -> None:
    """Refuse a payload beyond the arm's rated one (where known), stating the rating."""
    rated = robot.rated_payload_kg
    for key, value in (("plant.payload_kg", scenario.plant.payload_kg),
                       ("nominal.payload_kg", scenario.nominal.payload_kg)):  # fmt: skip
        if rated is not None and value > rated:
            raise InvalidParameterError(
                f"{key} = {value:g} kg is beyond the rated payload of {robot.name!r}, "
                f"{rated:g} kg; set robot.rated_payload_kg to study an overload"
            )


def check_holding_torque(plant, robot: RobotDescription, limit: np.ndarray, q0: np.ndarray,
                         payload: float, scenario: Scenario | None = None) -> None:  # fmt: skip
    """Refuse a plant whose joints cannot even hold it at the start posture: the gravity
    torque there beyond a joint's torque ``limit`` [N m] (with ``scenario``: the payloads
    they can hold named)."""
    data = mujoco.MjData(plant.model)
    data.qpos[plant.qadr] = q0
    mujoco.mj_forward(plant.model, data)
    gravity = data.qfrc_bias[plant.dadr]
    bad = np.flatnonzero(~(np.abs(gravity) <= limit))  # a non-finite torque too
    if bad.size:
        j = int(bad[np.argmax(np.nan_to_num(np.abs(gravity[bad]) / limit[bad], nan=np.inf))])
        held = ""
        if scenario is not None and payload > 0:
            held = "; " + _payload_range(
                "plant.payload_kg",
                robot,
                q0,
                limit,
                lambda m: truth_urdf(
                    replace(scenario, plant=replace(scenario.plant, payload_kg=m)), robot
                ),
            )
        raise InvalidParameterError(
            f"plant.payload_kg = {payload:g} kg: holding the arm at its start posture needs "
            f"{_torque(gravity[j])} at joint {robot.joint_names[j]!r}, beyond its torque limit "
            f"of {limit[j]:.4g} N m{held}"
        )


def check_model_holding(model: NominalModel, robot: RobotDescription, limit: np.ndarray,
                        q0: np.ndarray, scenario: Scenario) -> None:  # fmt: skip
    """Refuse a nominal payload whose gravity torque at the start posture, in the model the
    controllers are told, is beyond a joint's torque ``limit`` [N m] (or not finite): a model
    of a payload the arm cannot hold, whose controllers command beyond the limits from the
    first step."""
    payload = scenario.nominal.payload_kg
    if payload == 0.0:
        return
    gravity = model.gravity(q0)
    bad = np.flatnonzero(~(np.abs(gravity) <= limit))
    if bad.size:
        j = int(bad[np.argmax(np.nan_to_num(np.abs(gravity[bad]) / limit[bad], nan=np.inf))])
        held = _payload_range(
            "nominal.payload_kg",
            robot,
            q0,
            limit,
            lambda m: nominal_urdf(
                replace(scenario, nominal=replace(scenario.nominal, payload_kg=m)), robot
            ),
        )
        raise InvalidParameterError(
            f"nominal.payload_kg = {payload:g} kg: the model's gravity torque at the start "
            f"posture is {_torque(gravity[j])} at joint {robot.joint_names[j]!r}, beyond "
            f"its torque limit of {limit[j]:.4g} N m (a model of a payload the arm cannot hold: "
            f"its controllers would command beyond the limits from the first step); {held}"
        )


def _torque(value: float) -> str:
    return f"{abs(value):.4g} N m" if math.isfinite(value) else "a torque beyond any number"


def _payload_range(key: str, robot: RobotDescription, q0: np.ndarray, limit: np.ndarray,
                   urdf_with) -> str:  # fmt: skip
    """The payloads every joint holds at ``q0``, as words: "KEY may be at most M kg here".
    ``urdf_with(m)`` is the URDF with a payload of ``m`` [kg]; the gravity torque is affine in
    ``m`` (a point mass at the flange), so two payloads give it at every one."""
    g0, g1 = (KinematicModel(urdf_with(m), robot.joint_names).gravity(q0) for m in (0.0, 1.0))
    slope, most = g1 - g0, math.inf
    for j in np.flatnonzero(slope):
        ends = sorted(((-limit[j] - g0[j]) / slope[j], (limit[j] - g0[j]) / slope[j]))
        most = min(most, ends[1])
    if not most > 0.0:
        return f"{key} may be 0 kg only here (the arm alone takes the joints' torque)"
    return f"{key} may be at most {most:.4g} kg here (0 to {most:.4g} kg)"


def module_data(scenario: Scenario, robot: RobotDescription):
    """The joint modules of the truth and of the model (what the drive and the controllers are
    told): the robot's, with ``plant.modules`` / ``nominal.modules`` applied."""
    names = robot.joint_names
    truth = apply_module_overrides(robot.modules, scenario.plant.modules, "plant.modules", names)
    model = apply_module_overrides(
        robot.modules, scenario.nominal.modules, "nominal.modules", names
    )
    return truth, model


STREAMS = ("links", "encoders", "disturbance")


def plant_streams(seed: int) -> dict[str, np.random.Generator]:
    """Independent random streams of one plant seed, one per effect drawn from it
    (``numpy.random.SeedSequence.spawn``): changing one effect's draws leaves the others'."""
    children = np.random.SeedSequence(seed).spawn(len(STREAMS))
    return {name: np.random.default_rng(c) for name, c in zip(STREAMS, children, strict=True)}


def link_mass_scales(scenario: Scenario, robot: RobotDescription) -> dict[str, float]:
    """Per-link mass/inertia factors of the truth: ``mass_scale (1 + U(-spread, spread))``."""
    plant = scenario.plant
    rng = plant_streams(plant.seed)["links"]
    links = urdf_tools.inertial_links(robot.urdf)
    spread = abs(plant.mass_spread)  # a spread of -0.0 (>= 0, as checked) is none: U(0, -0) fails
    draws = rng.uniform(-spread, spread, len(links))
    return {link: plant.mass_scale * (1.0 + d) for link, d in zip(links, draws, strict=True)}


def truth_urdf(scenario: Scenario, robot: RobotDescription) -> str:
    urdf = urdf_tools.scale_inertials(robot.urdf, link_mass_scales(scenario, robot))
    return urdf_tools.add_payload(
        urdf, robot.flange_link, scenario.plant.payload_kg, robot.payload_offset
    )


def nominal_urdf(scenario: Scenario, robot: RobotDescription) -> str:
    return urdf_tools.add_payload(
        robot.urdf, robot.flange_link, scenario.nominal.payload_kg, robot.payload_offset
    )


def build_simulation(
    scenario: Scenario,
    controller: str,
    gains: Mapping[str, Any] | None = None,
    robot: RobotDescription | None = None,
    task: Constraint | Callable[[RobotDescription], Constraint] | None = None,
) -> Simulation:
    """A :class:`Simulation` of ``controller`` on ``scenario`` (gains: the scenario's unless
    given).

    ``task``: a constraint of your own in place of the scenario's, or a factory that makes one
    from the robot description (the scenario still gives the robot, the plant, the initial
    offset and the duration; the run starts at home, or at the constraint's joint reference at
    t = 0 where it has one, plus the initial offset). It is also what the run measures (its rows'
    error where it is a task-space constraint, its residual ``||A qdot - b||`` otherwise);
    only controllers that run task-space rows (uk-*, osc) can follow one that gives no joint
    reference.
    """
    robot = robot or resolve_robot(scenario)
    check_payload(scenario, robot)
    plant_spec, nominal_spec, sim = scenario.plant, scenario.nominal, scenario.simulation
    # the smallest log of the run, refused before an end-effector task's inverse kinematics
    # allocates its own (the run checks its whole log again, diagnostics and rows included)
    duration = scenario.task.duration_s
    steps = v.control_steps(duration, sim.dt, "task.duration_s", "simulation.dt")
    origin = ""
    if scenario.task.recorded:  # its duration may be the file's span: say so
        origin = (f" (task.duration_s, with {scenario.task.reference} played at task.time_scale "
                  f"{scenario.task.time_scale:g})")  # fmt: skip
    check_log_bytes(log_bytes(steps, robot.n), duration, sim.dt, sim.max_log_gb * 1e9, origin,
                    LOG_FIELDS)  # fmt: skip
    true_base, drive_modules = module_data(scenario, robot)
    true_modules = []
    for joint, m in zip(robot.joint_names, true_base, strict=True):
        try:
            true_modules.append(
                m.with_deviation(
                    k_t_scale=plant_spec.k_t_scale,
                    inertia_scale=plant_spec.rotor_inertia_scale,
                    friction_scale=plant_spec.friction_scale,
                )
            )
        except InvalidParameterError as exc:  # a field beyond its range once scaled
            raise InvalidParameterError(
                f"plant.k_t_scale = {plant_spec.k_t_scale:g}, plant.rotor_inertia_scale = "
                f"{plant_spec.rotor_inertia_scale:g}, plant.friction_scale = "
                f"{plant_spec.friction_scale:g} on joint {joint!r} (module {m.name!r}): {exc}"
            ) from exc
    with _naming_source(robot):  # MuJoCo's refusal of a user's URDF names the file
        mj_model = build_mujoco(
            truth_urdf(scenario, robot),
            robot.joint_names,
            [m.reflected_inertia for m in true_modules],
            [m.reflected_damping for m in true_modules],
            sim.dt / sim.plant_substeps,
            mesh_dir=robot.mesh_dirs[0] if robot.mesh_dirs else None,
        )
    kwargs = (
        {"velocity_reversal": plant_spec.velocity_reversal}
        if plant_spec.friction == "stribeck"
        else {}
    )
    streams = plant_streams(plant_spec.seed)
    disturbance = plant_spec.disturbance
    if disturbance.random_phase:
        disturbance = replace(disturbance, phase_deg=float(streams["disturbance"].uniform(0, 360)))
    plant = MujocoPlant(
        mj_model,
        robot.joint_names,
        make_friction(plant_spec.friction, [m.friction for m in true_modules], **kwargs),
        disturbance,
        substeps=sim.plant_substeps,
    )
    actuator = JointModuleActuator(true_modules, sim.dt, drive_modules=drive_modules)
    nominal_modules = [
        m.with_deviation(friction_scale=nominal_spec.friction_scale) for m in drive_modules
    ]
    if nominal_spec.friction_smoothing is not None:
        nominal_modules = [
            replace(m, friction=replace(m.friction, smoothing=nominal_spec.friction_smoothing))
            for m in nominal_modules
        ]
    chosen = dict(gains if gains is not None else scenario.controllers.get(controller, {}))
    kappa = split_kappa(controller, chosen, scenario.task.kappa)
    measurement = None
    constraint, own = task, "task"  # own: whose the constraint is, in an error
    if constraint is None and scenario.task.constraint is not None:
        own = f"task.constraint {scenario.task.constraint!r}"
        constraint = load_object(scenario.task.constraint, "task.constraint")
        constraint = _factory(constraint, dict(scenario.task.constraint_options), own)
    if constraint is not None:  # a task of one's own: from home (or its joint reference)
        if callable(constraint) and not isinstance(constraint, Constraint):
            with user_code(own, "calling its factory(robot)"):
                constraint = constraint(robot)
            if not isinstance(constraint, Constraint):
                got = " ".join(filter(None, (type(constraint).__name__, _short(constraint))))
                raise ScenarioError(
                    f"{own}: its factory returned {got}, not a cobot_uk.constraints.Constraint"
                )
        with _checking(own, f"reading {type(constraint).__name__}'s m, n, frames and "
                       "joint_reference(0.0)"):  # fmt: skip
            task, measurement = _own_constraint(constraint, robot, controller)
            start = _reference_start(task, robot.n)
        offset = _per_joint_deg("task.initial_offset_deg", scenario.task.initial_offset_deg,
                                robot.n)  # fmt: skip
        q0 = (robot.home if start is None else start) + offset
        check_within_limits(robot, q0, "initial (home or the reference at t=0, + offset)")
    elif scenario.task.task_space:
        task, q0, measurement = _end_effector_task(scenario, robot, controller, kappa)
    else:
        traj = make_trajectory(scenario.task, robot)
        task = JointTrajectoryConstraint(traj, kappa)
        q0 = initial_state(scenario.task, robot, traj)
    with _naming_source(robot):  # and Pinocchio's
        model = NominalModel(
            nominal_urdf(scenario, robot),
            robot.joint_names,
            np.array([m.reflected_inertia for m in nominal_modules]),
            np.array([m.reflected_damping for m in nominal_modules]),
            make_friction(nominal_spec.friction, [m.friction for m in nominal_modules]),
            frames=task.frames,
        )
    check_holding_torque(plant, robot, actuator.torque_limit, q0, plant_spec.payload_kg,
                         scenario)  # fmt: skip
    check_model_holding(model, robot, np.array([m.torque_limit for m in nominal_modules]), q0,
                        scenario)  # fmt: skip
    state0 = model.update(q0, np.zeros(robot.n))
    checking = (  # a task of the user's: its code failing is named so
        _checking(own, f"{type(task).__name__}.evaluate(state, 0.0)")
        if constraint is not None
        else contextlib.nullcontext()
    )
    with checking:
        before = (task.m, task.n)  # a user's: checked by _own_constraint
        check_constraint(task, state0, 0.0)  # the task's m, n and shapes, before any run
        if (task.m, task.n) != before:
            raise InvalidParameterError(
                f"constraint {type(task).__name__}: its evaluate(state, 0.0) changed m, n from "
                f"{before} to {(task.m, task.n)}; a constraint's rows m and joints n are fixed "
                "once it is built"
            )
    inertia = np.diag(state0.M).copy()
    limit = np.array([m.torque_limit for m in nominal_modules])
    context = ControllerContext(robot.n, sim.dt, limit, inertia)
    ctrl = make_controller(controller, context, chosen)
    _check_diagnostic_layout(controller, ctrl, task)
    # a constraint of a scenario's task.constraint: its faults in a run are a failed run naming
    # it (one given to this function as an object is the caller's: its errors are raised)
    owner = own if constraint is not None and own != "task" else None
    return Simulation(
        robot_name=robot.name,
        joint_names=robot.joint_names,
        plant=plant,
        actuator=actuator,
        model=model,
        controller=ctrl,
        task=task,
        sensors=Encoders(
            true_modules,
            sim.dt,
            ideal=plant_spec.ideal_sensors,
            quantise=plant_spec.encoder_quantisation,
            velocity_filter=plant_spec.velocity_filter,
            offset=streams["encoders"].uniform(0.0, 1.0, robot.n),
        ),
        q0=q0,
        dt=sim.dt,
        max_speed=sim.max_speed,
        measurement=measurement,
        check_every_step=sim.check_task_every_step,
        max_torque_ratio=sim.max_torque_ratio,
        torque_fault_s=sim.torque_fault_s,
        max_error=np.deg2rad(sim.max_joint_error_deg),  # any joint, where there is a reference
        max_task_error=sim.max_task_error_mm / 1000.0,  # an end-effector task's position
        max_log_bytes=sim.max_log_gb * 1e9,
        task_owner=owner,
        log_fields=LOG_FIELDS,
    )


def _check_diagnostic_layout(name: str, ctrl, task: Constraint) -> None:
    """The controller's ``diagnostic_sizes(task)`` and ``diagnostic_units(task)``, checked
    before any run (:func:`~cobot_uk.controllers.base.diagnostic_layout`): a user's method
    raising, or returning what the log cannot be laid out by, is bad input naming it."""
    own = f"controller {name!r}"
    with user_code(own, "its diagnostic_sizes(task)"):
        sizes = ctrl.diagnostic_sizes(task)
    with user_code(own, "its diagnostic_units(task)"):
        units = ctrl.diagnostic_units(task)
    try:
        diagnostic_layout(sizes, units)
    except InvalidParameterError as exc:
        raise InvalidParameterError(f"{own}: {exc}") from None


def _naming_source(robot: RobotDescription):
    """Errors within naming the URDF file of a user's arm (none for a registered robot)."""
    return naming_urdf(robot.source) if robot.source else contextlib.nullcontext()


def _reference_start(task: Constraint, n: int) -> np.ndarray | None:
    """The joint positions (n,) of a user's constraint's joint reference at t = 0, or None
    where it has none; anything else it returns is refused, saying what was expected."""
    ref = task.joint_reference(0.0)
    if ref is None:
        return None
    q = getattr(ref, "q", None)
    try:
        q = np.asarray(q, dtype=float)
    except (TypeError, ValueError):
        q = None
    if q is None or q.shape != (n,) or not np.all(np.isfinite(q)):
        raise InvalidParameterError(
            f"constraint {type(task).__name__}: joint_reference(0.0) must return None (no joint "
            f"reference) or a TrajectoryPoint whose q holds {n} finite joint positions, got "
            f"{_short(ref) or type(ref).__name__}"
        )
    return q


@contextlib.contextmanager
def _checking(own: str, doing: str):
    """A user's constraint checked: its code failing is named with its line
    (:func:`~cobot_uk.imports.user_code`), and the library's own finding (a shape, ``m``,
    ``n``) is named by the import path that gave the constraint, where one did."""
    try:
        with user_code(own, doing):
            yield
    except InvalidParameterError as exc:
        if own == "task" or str(exc).startswith(own):
            raise
        raise InvalidParameterError(f"{own}: {exc}") from exc


def _factory(obj, options: dict, own: str):
    """A scenario's ``task.constraint``: a factory ``f(robot, **options)`` (or a class); the
    options are checked against its signature before it is called, and an exception it
    raises is the user's code failing (:func:`~cobot_uk.imports.user_code`)."""
    if not callable(obj):
        raise ScenarioError(
            f"task.constraint must name a callable: f(robot, **options), got {_short(obj)}"
        )
    name = getattr(obj, "__qualname__", type(obj).__name__)
    if inspect.isclass(obj) and inspect.isabstract(obj):
        missing = ", ".join(sorted(obj.__abstractmethods__))
        raise ScenarioError(
            f"{own}: {name} does not define {missing} (a Constraint implements "
            "evaluate(state, t), its terms A, b, c)"
        )

    def make(robot):
        try:
            signature = inspect.signature(obj)
        except (TypeError, ValueError):  # a callable without one (a builtin): called as is
            signature = None
        if signature is not None:
            try:
                signature.bind(robot, **options)
            except TypeError as exc:
                raise ScenarioError(
                    f"{own}: {exc} (task.constraint_options: {sorted(options)})"
                ) from exc
        with user_code(own, f"calling {name}(robot, **task.constraint_options)"):
            return obj(robot, **options)

    return make


def _own_constraint(constraint: Constraint, robot: RobotDescription, controller: str):
    """A user's constraint as the control task, and as the measured one."""
    check_dimensions(constraint, robot.n)
    if constraint.joint_reference(0.0) is not None:  # a joint task: logged as one
        return constraint, None
    cls = controller_class(controller)
    if not (cls.task_space or cls.follows_constraint):
        raise InvalidParameterError(
            f"controller {controller!r} follows joint references; a task-space constraint "
            "needs a controller that runs its rows (uk-*, osc)"
        )
    if not isinstance(constraint, TaskSpaceConstraint) and not cls.follows_constraint:
        raise InvalidParameterError(
            f"controller {controller!r} needs the error coordinates (task_terms) that "
            f"{type(constraint).__name__} does not give; a uk-* controller follows it"
        )
    frame = constraint.frames[0] if constraint.frames else robot.ee_frame
    kin = KinematicModel(robot.urdf, robot.joint_names, constraint.frames or (frame,))
    return constraint, TaskMeasurement(constraint, kin, frame)


def _end_effector_task(scenario: Scenario, robot: RobotDescription, controller: str, kappa):
    """The control task, the start and the measurement of an end-effector task.

    Controllers that run task-space rows get the task's rows (with their own ``kappa``); the
    others the joint reference of the task's inverse kinematics, which also gives the start
    and checks limits and reach before any run.
    """
    frame = robot.ee_frame
    ik = task_ik(scenario.task, robot, frame, scenario.simulation.dt)
    if controller_class(controller).task_space:
        task = make_task_constraint(scenario.task, robot, frame, kappa)
    else:
        task = JointTrajectoryConstraint(ik.trajectory, kappa)
    offset = _per_joint_deg("task.initial_offset_deg", scenario.task.initial_offset_deg, robot.n)
    q0 = ik.q0 + offset
    check_within_limits(robot, q0, "initial (start of the task + initial offset)")
    rows = make_task_constraint(scenario.task, robot, frame)
    kin = KinematicModel(robot.urdf, robot.joint_names, rows.frames)
    return task, q0, TaskMeasurement(rows, kin, frame)
