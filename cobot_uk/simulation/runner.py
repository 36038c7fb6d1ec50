"""The closed loop: sensors -> nominal model -> controller -> actuator -> MuJoCo, at 1 kHz."""

from __future__ import annotations

import contextlib
import math
import os
import traceback
from collections.abc import Callable

import numpy as np

from cobot_uk import validation as v
from cobot_uk.actuators.joint_module import JointModuleActuator
from cobot_uk.constraints.base import Constraint, check_constraint, check_dimensions
from cobot_uk.controllers.base import Controller, diagnostic_layout
from cobot_uk.dynamics.model import NominalModel
from cobot_uk.errors import (
    CobotUKError,
    ControllerError,
    InvalidParameterError,
    SimulationDivergedError,
    described,
    one_line,
    raised_at,
    raised_in_users_code,
)
from cobot_uk.kernel_cache import compile_note
from cobot_uk.sensors.encoder import Encoders
from cobot_uk.simulation.compiled import (
    PROGRESS,
    command_fault_compiled,
    run_compiled,
    state_error,
    state_fault_compiled,
    why_not_compiled,
)
from cobot_uk.simulation.measurement import TaskMeasurement
from cobot_uk.simulation.plant import MujocoPlant
from cobot_uk.simulation.result import RunResult

MAX_LOG_BYTES = 4e9  # the largest log a run may allocate [bytes]
_F64 = np.dtype(np.float64)


class Simulation:
    """One controller on one plant; :meth:`run` returns a :class:`RunResult`.

    A run stops with :class:`SimulationDivergedError`, whose ``result`` holds the log of the
    steps that finished (``completed = False``, the cause in ``message``), when

    * the joint state becomes non-finite or a joint speed exceeds ``max_speed`` [rad/s];
    * the commanded torque becomes non-finite, or exceeds ``max_torque_ratio`` times a joint's
      torque limit for ``torque_fault_s`` [s] without a break while the error does not fall by
      10 % (a runaway; a saturated step that is getting there is not one);
    * a joint's tracking error exceeds ``max_error`` [rad] (where the task gives a joint
      reference), or a measured end-effector task's position error norm exceeds
      ``max_task_error`` [m] (``None``: no bound).

    A controller whose own code fails stops it with :class:`~cobot_uk.errors.ControllerError`,
    which carries the finished steps the same way: its ``reset``, ``compute`` or
    ``diagnostics`` raised (any exception but the package's own errors and Ctrl-C, a
    ``SystemExit`` included), or ``compute`` returned something other than a NumPy array of
    ``n`` real numbers, shape ``(n,)`` (a list, a scalar, ``None``, a complex or an ``(n, 1)``
    array: checked as the command enters the loop, every step; a real array of another dtype
    is taken as float64). A constraint of one's own (``task_owner`` names it, as the error
    does: ``"task.constraint 'pkg.mod:factory'"``) whose ``evaluate`` raises, returns terms of
    the wrong shape, or whose ``m`` or ``n`` changes during the run stops it the same way,
    the :class:`~cobot_uk.errors.ControllerError` naming the constraint, the time and what was
    expected.

    Ctrl-C stops it with :class:`SimulationInterruptedError` (a ``KeyboardInterrupt``) that
    carries the finished steps the same way. A log that would need more than
    ``max_log_bytes`` is refused before it is allocated, the refusal naming what sets the
    duration and the limit (``log_fields``: the scenario's fields, where it was built from one).

    A run takes the compiled fast path (:mod:`cobot_uk.simulation.compiled`) where every part
    has a compiled form (a joint trajectory task, a registered controller, the shipped sensors,
    actuator and friction models) and ``compiled`` is True (the default, unless the environment
    sets ``COBOT_UK_COMPILED=0``), and the Python path otherwise (a controller or constraint of
    one's own, task-space rows); both give the same log to rounding. :meth:`path` says which a
    run takes and why; ``last_path`` which the last took.
    """

    def __init__(
        self,
        *,
        robot_name: str,
        joint_names: tuple[str, ...],
        plant: MujocoPlant,
        actuator: JointModuleActuator,
        model: NominalModel,
        controller: Controller,
        task: Constraint,
        sensors: Encoders | None = None,
        q0: np.ndarray,
        qdot0: np.ndarray | None = None,
        dt: float = 1e-3,
        max_speed: float = 50.0,
        measurement: TaskMeasurement | None = None,
        check_every_step: bool = False,
        max_torque_ratio: float = 10.0,
        torque_fault_s: float = 1.0,
        max_error: float | None = None,
        max_task_error: float | None = None,
        max_log_bytes: float = MAX_LOG_BYTES,
        compiled: bool | None = None,
        task_owner: str | None = None,
        log_fields: tuple[str, str] = ("duration", "max_log_bytes"),
    ):
        self.robot_name = robot_name
        self.joint_names = tuple(joint_names)
        self.plant = plant
        self.actuator = actuator
        self.model = model
        self.controller = controller
        self.task = task
        # whose the task is, where it is a user's constraint (its faults: a failed run)
        self.task_owner = task_owner
        # no sensor model given: the controllers see the exact state
        self.sensors = sensors or Encoders(actuator.modules, dt, ideal=True)
        self.q0 = v.vector("q0", q0, len(self.joint_names))
        self.qdot0 = np.zeros_like(self.q0) if qdot0 is None else v.vector("qdot0", qdot0)
        self.dt = v.positive("dt", dt)
        self.max_speed = v.positive("max_speed", max_speed)
        self.measurement = measurement  # an end-effector task, measured on the true state
        # the task's shapes are checked at the first step; every step as well if asked (debug)
        self.check_every_step = bool(check_every_step)
        self.max_torque_ratio = v.positive("max_torque_ratio", max_torque_ratio)
        self.torque_fault_s = v.positive("torque_fault_s", torque_fault_s)
        self.max_error = None if max_error is None else v.positive("max_error", max_error)
        self.max_task_error = (None if max_task_error is None
                               else v.positive("max_task_error", max_task_error))  # fmt: skip
        self.max_log_bytes = v.positive("max_log_bytes", max_log_bytes)
        self.log_fields = log_fields  # (what sets the duration, the limit), as the user names them
        # the fast path where every part has a compiled form (cobot_uk.simulation.compiled);
        # None: unless the environment sets COBOT_UK_COMPILED=0 (every run on the Python path)
        if compiled is None:
            compiled = os.environ.get("COBOT_UK_COMPILED", "1").strip() != "0"
        self.compiled = bool(compiled)
        self.last_path = ""  # the path the last run took: "compiled" or "python"
        if abs(plant.timestep * plant.substeps - self.dt) > 1e-12:
            raise v.InvalidParameterError(
                f"plant timestep x substeps ({plant.timestep:g} x {plant.substeps}) must equal "
                f"the control period dt = {self.dt:g}"
            )

    def effective_gains(self) -> dict:
        """The controller's gains, with the constraint rate ``kappa`` for ``uk-*`` controllers."""
        gains = self.controller.gains.as_dict()
        if self.controller.follows_constraint and hasattr(self.task, "kappa"):
            kappa = np.atleast_1d(np.asarray(self.task.kappa, dtype=float))  # a user's: a number
            gains["kappa"] = float(kappa[0]) if np.all(kappa == kappa[0]) else kappa.tolist()
        return gains

    def path(self) -> tuple[str, str]:
        """``("compiled" | "python", why)``: the path a run of this simulation takes."""
        if not self.compiled:
            return "python", "compiled = False"
        why = why_not_compiled(self)
        return ("python", why) if why else ("compiled", "every part has a compiled form")

    def steps_for(self, duration: float) -> int:
        """The number of control steps of ``duration`` [s]: a whole number of periods."""
        return v.control_steps(v.positive("duration", duration), self.dt)

    def log_bytes(self, duration: float, sizes: dict[str, int] | None = None) -> int:
        """The memory the log of a run of ``duration`` [s] takes [bytes] (``sizes``: the
        controller's diagnostic sizes, asked of it where not given)."""
        if sizes is None:
            sizes = self.controller.diagnostic_sizes(self.task)
        extra = sum(sizes.values())
        if self.measurement is not None:
            extra += 5 + 2 * self.task.m
        return log_bytes(self.steps_for(duration), len(self.joint_names), extra)

    def check_memory(self, duration: float, sizes: dict[str, int] | None = None) -> None:
        """Refuse a run of ``duration`` [s] whose log would need more than ``max_log_bytes``."""
        check_log_bytes(self.log_bytes(duration, sizes), duration, self.dt, self.max_log_bytes,
                        fields=self.log_fields)  # fmt: skip

    def run(self, duration: float, progress: Callable[[float], None] | None = None) -> RunResult:
        """``duration`` [s] from the start, a fresh run (plant, sensors, actuator and controller
        reset); ``progress(fraction)`` is called every hundredth of it. A run that compiles the
        fast kernels (the first after an install or an edit) says so in a line on stderr."""
        with compile_note() as note:
            return self._run(duration, note.before(progress))

    def compile_kernels(self) -> bool:
        """Compile (or load from the on-disk cache) the kernels a run on the compiled path
        takes, by one control step (of the library's own parts: the next run starts afresh and
        is the same); True where it did, False for a run on the Python path (which compiles its
        kernels in its first step). A fault of that step is left to the run to report."""
        if self.path()[0] != "compiled":
            return False
        with contextlib.suppress(CobotUKError):
            self.run(self.dt)
        return True

    def _run(self, duration: float, progress: Callable[[float], None] | None) -> RunResult:
        steps = self.steps_for(duration)
        sizes, units = self._layout()
        self.check_memory(duration, sizes)
        ctrl, task, plant, actuator, model = (
            self.controller,
            self.task,
            self.plant,
            self.actuator,
            self.model,
        )
        measure = self.measurement
        try:
            check_dimensions(task, len(self.joint_names))  # before the log is sized from it
            has_ref = task.joint_reference(0.0) is not None
            log = RunResult.allocate(
                ctrl.name,
                self.robot_name,
                self.joint_names,
                self.dt,
                steps,
                sizes,
                has_reference=has_ref,
                diagnostic_units=units,
            )
            if measure is not None:
                log.task = measure.allocate(steps)
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # a user's constraint, changed since it was built
            if self.task_owner is None:
                raise
            empty = RunResult.allocate(ctrl.name, self.robot_name, self.joint_names, self.dt,
                                       0, {}, has_reference=False)  # fmt: skip
            raise self._task_failed(empty, 0, exc) from exc
        shape0 = (task.m, task.n)  # a user's constraint's, checked against after a fault
        plant.reset(self.q0, self.qdot0)
        sensors = self.sensors
        sensors.reset(self.q0, self.qdot0)
        actuator.reset()
        try:
            ctrl.reset()
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # a controller's own code (SystemExit too): a failed run
            if not self._own_fault(exc):
                raise
            raise self._failed(log, 0, "reset", exc) from exc
        every = max(1, steps // 100)
        diag = log.diagnostics
        # asked every step where it declares diagnostics or has a diagnostics of its own (what
        # it returns is checked: a wrong type or an undeclared name is a failed run)
        ask = bool(diag) or type(ctrl).diagnostics is not Controller.diagnostics
        max_speed = self.max_speed
        over_limit = self.max_torque_ratio * actuator.torque_limit
        fault_steps = max(1, round(self.torque_fault_s / self.dt))
        over = 0  # consecutive steps with a command beyond over_limit
        err0 = math.inf  # the error when the command went beyond
        bound, task_bound = self.max_error, self.max_task_error
        ref_check = has_ref and bound is not None
        pos_rows = None
        if measure is not None and len(log.task.units):
            pos_rows = np.array([u == "m" for u in log.task.units], dtype=bool)
            if not pos_rows.any():
                pos_rows = None
        self.last_path = "compiled"
        if self.path()[0] == "compiled" and run_compiled(self, log, steps, progress):
            if progress is not None:
                progress(1.0)
            return log
        self.last_path = "python"
        n = len(self.joint_names)
        k = 0
        try:
            for k in range(steps):
                t = k * self.dt
                q, qdot = plant.q, plant.qdot
                log.q[k] = q
                log.qdot[k] = qdot
                if has_ref:
                    ref = task.joint_reference(t)
                    log.q_ref[k] = ref.q
                    log.qdot_ref[k] = ref.qdot
                # the compiled path's own checks and messages of the state
                q_ref, limit = (log.q_ref[k], bound) if ref_check else (q, math.inf)
                fault, j = state_fault_compiled(q, qdot, q_ref, max_speed, limit)
                if fault:
                    raise state_error(self, log, k, fault, j, bound)
                if measure is not None:
                    try:
                        measure.record(log.task, k, q, qdot, t)
                    except KeyboardInterrupt:
                        raise
                    except BaseException as exc:
                        state = model.update(*sensors.measure(q, qdot), t)
                        fault = self._task_fault(log, k, state, t, shape0)
                        if fault is None:
                            raise
                        raise fault from exc
                    if pos_rows is not None and task_bound is not None:
                        e = float(np.linalg.norm(log.task.error[k, pos_rows]))
                        if e > task_bound:
                            what = (
                                f"the position error {e:.4g} m exceeds max_task_error "
                                f"{task_bound:g} m"
                            )
                            raise self._diverged(log, k, t, what)
                state = model.update(*sensors.measure(q, qdot), t)
                if k == 0 or self.check_every_step:
                    try:
                        check_constraint(task, state, t)
                    except KeyboardInterrupt:
                        raise
                    except BaseException as exc:  # a user's constraint failing: a failed run
                        if self.task_owner is None:
                            raise
                        raise self._task_failed(log, k, exc) from exc
                try:
                    tau_cmd = ctrl.compute(state, t, task)
                except KeyboardInterrupt:
                    raise
                except BaseException as exc:  # a controller's (or a constraint's) own code
                    fault = self._task_fault(log, k, state, t, shape0)
                    if fault is not None:
                        raise fault from exc
                    if not self._own_fault(exc):
                        raise
                    raise self._failed(log, k, "compute", exc) from exc
                # (ndim and shape[0], not shape == (n,): no tuple made a step)
                if type(tau_cmd) is not np.ndarray or tau_cmd.ndim != 1 or (
                        tau_cmd.shape[0] != n or tau_cmd.dtype != _F64):  # fmt: skip
                    tau_cmd = self._command(tau_cmd, log, k)
                beyond = command_fault_compiled(tau_cmd, over_limit)  # -1 non-finite, 1 beyond, 0
                if beyond < 0:
                    what = f"the torque command became non-finite: {tau_cmd}"
                    raise self._diverged(log, k, t, what)
                if beyond:
                    over += 1
                    if over == 1:
                        err0 = self._error_now(log, k, has_ref, pos_rows)
                    elif over >= fault_steps:
                        err = self._error_now(log, k, has_ref, pos_rows)
                        if err < PROGRESS * err0:  # saturated, but getting there: a transient
                            over, err0 = 0, err
                        else:
                            j = int(np.argmax(np.abs(tau_cmd) / over_limit))
                            what = self._runaway(j, tau_cmd, over_limit, err0, err)
                            raise self._diverged(log, k, t, what)
                else:
                    over = 0
                out = actuator.step(tau_cmd, qdot)  # the motor turns at the true speed
                plant.step(out.tau)
                log.tau_cmd[k] = tau_cmd
                log.tau[k] = out.tau
                log.current[k] = out.i_q
                log.current_ref[k] = out.i_q_ref
                log.voltage[k] = out.u_q
                log.voltage_saturated[k] = out.voltage_saturated
                log.friction[k] = plant.friction_torque
                if ask:
                    try:
                        values = ctrl.diagnostics()
                    except KeyboardInterrupt:
                        raise
                    except BaseException as exc:
                        if not self._own_fault(exc):
                            raise
                        raise self._failed(log, k, "diagnostics", exc) from exc
                    try:
                        for name, value in values.items():
                            diag[name][k] = value
                    except KeyboardInterrupt:
                        raise
                    except BaseException as exc:
                        raise self._bad_diagnostics(log, k, values, exc) from exc
                if progress is not None and k % every == 0:
                    progress(k / steps)
        except KeyboardInterrupt:
            raise self._interrupted(log, k, steps) from None
        if progress is not None:
            progress(1.0)
        return log

    def _runaway(self, j: int, tau_cmd, over_limit, err0: float, err: float) -> str:
        return (f"the torque command of joint {self.joint_names[j]!r} stayed beyond "
                f"{self.max_torque_ratio:g}x its limit ({over_limit[j] / self.max_torque_ratio:.4g}"
                f" N m) for {self.torque_fault_s:g} s (now {tau_cmd[j]:.4g} N m) while the "
                f"error did not fall (from {err0:.4g} to {err:.4g})")  # fmt: skip

    def _interrupted(self, log: RunResult, k: int, steps: int) -> SimulationInterruptedError:
        message = (f"controller {self.controller.name!r} on {self.robot_name!r}: interrupted at "
                   f"t = {k * self.dt:.4f} s after {k} of {steps} steps")  # fmt: skip
        return SimulationInterruptedError(message, log.truncated(k, message))

    @staticmethod
    def _error_now(log: RunResult, k: int, has_ref: bool, pos_rows) -> float:
        """The run's error at step ``k``: the largest joint error [rad] where there is a joint
        reference, else the task's position error [m], else infinity (no measure of progress)."""
        if has_ref:
            return float(np.abs(log.q_ref[k] - log.q[k]).max())
        if log.task is not None and len(log.task.units):
            rows = log.task.error[k] if pos_rows is None else log.task.error[k, pos_rows]
            return float(np.linalg.norm(rows))  # the position rows only where there are some
        return math.inf

    def _command(self, tau, log: RunResult, k: int) -> np.ndarray:
        """``tau`` as the step's command: a real array of shape (n,) as float64, else the
        :class:`ControllerError` that says what was expected."""
        n = len(self.joint_names)
        problem = command_problem(tau, n)
        if problem is None:
            return np.asarray(tau, dtype=np.float64)
        message = (f"{self._stopped_at(k)}: its compute returned {problem}; a joint torque "
                   f"command is a NumPy array of {n} real number{'s' * (n != 1)} [N m], shape "
                   f"({n},)")  # fmt: skip
        raise ControllerError(message, result=log.truncated(k, message))

    def _own_fault(self, exc: BaseException) -> bool:
        """Whether ``exc``, raised by a controller's method during a run, is its own code
        failing (a failed run): any exception but one of the package's own errors raised by
        the library alone; one of those raised by (or through) a user's controller's code is
        its failure too (told by where it was raised, not by its type)."""
        return not isinstance(exc, CobotUKError) or raised_in_users_code(exc, type(self.controller))

    def _empty(self) -> RunResult:
        return RunResult.allocate(self.controller.name, self.robot_name, self.joint_names,
                                  self.dt, 0, {}, has_reference=False)  # fmt: skip

    def _layout(self) -> tuple[dict[str, int], dict]:
        """The controller's diagnostic sizes and units for the run's task, checked
        (:func:`~cobot_uk.controllers.base.diagnostic_layout`); its method raising, or
        returning what is not one, is a failed run (a :class:`ControllerError`, no step)."""
        ctrl, method = self.controller, "diagnostic_sizes"
        try:
            sizes = ctrl.diagnostic_sizes(self.task)
            method = "diagnostic_units"
            units = ctrl.diagnostic_units(self.task)
        except KeyboardInterrupt:
            raise
        except BaseException as exc:
            if not self._own_fault(exc):
                raise
            raise self._failed(self._empty(), 0, method, exc) from exc
        try:
            return diagnostic_layout(sizes, units)
        except InvalidParameterError as exc:
            message = f"{self._stopped_at(0)}: {exc}"
            raise ControllerError(message, result=self._empty().truncated(0, message)) from None

    def _bad_diagnostics(self, log: RunResult, k: int, values, exc: BaseException):
        """The error of a run whose controller's ``diagnostics()`` at step ``k`` returned
        ``values``, which could not be logged (``exc``): what was expected."""
        diag = log.diagnostics
        declared = ", ".join(f"{n!r} ({a.shape[1]})" for n, a in diag.items()) or "none"
        if not hasattr(values, "items"):
            what = f"returned {described(values)}, not a dict"
        else:
            what = f"returned a value it could not log ({one_line(exc)})"
            with contextlib.suppress(Exception):
                for name, value in values.items():
                    if name not in diag:
                        what = (f"returned {described(name)}, which its diagnostic_sizes "
                                "does not declare")  # fmt: skip
                        break
                    size = diag[name].shape[1]
                    arr = np.asarray(value)
                    if arr.dtype.kind not in "biuf" or arr.size != size:
                        what = (f"returned {name!r} = {described(value)}, not {size} real "
                                f"number{'s' * (size != 1)}")  # fmt: skip
                        break
        message = (f"{self._stopped_at(k)}: its diagnostics {what}; diagnostics() returns a dict "
                   "of the names its diagnostic_sizes(task) declares (declared: "
                   f"{declared}) -> that many real numbers")  # fmt: skip
        return ControllerError(message, result=log.truncated(k, message))

    def _failed(self, log: RunResult, k: int, method: str, exc: BaseException) -> ControllerError:
        """The error of a run whose controller's ``method`` raised ``exc`` at step ``k``; its
        log keeps the ``k`` finished steps."""
        where = raised_at(exc, type(self.controller))
        message = (f"{self._stopped_at(k)}: its {method} raised {one_line(exc)}"
                   + (f" (at {where})" if where else ""))  # fmt: skip
        return ControllerError(message, result=log.truncated(k, message), where=where,
                               traceback="".join(traceback.format_exception(exc)))  # fmt: skip

    def _task_fault(self, log: RunResult, k: int, state, t: float,
                    shape0: tuple[int, int]) -> ControllerError | None:  # fmt: skip
        """Where a step failed and the task is a user's constraint: the
        :class:`ControllerError` naming it where it is at fault (its ``m`` or ``n`` changed
        since the run started, its terms at ``state`` are not what ``m`` and ``n`` ask for, or
        its ``evaluate`` raises), else None (the task is not a user's, or not at fault)."""
        if self.task_owner is None:
            return None
        task = self.task
        shape = (getattr(task, "m", None), getattr(task, "n", None))
        if shape != shape0:
            m0, n0 = shape0
            what = (f"its m, n changed from ({m0}, {n0}) to ({shape[0]!r}, {shape[1]!r}) during "
                    "the run; a constraint's rows m and joints n are fixed once it is built "
                    f"(evaluate returning A of shape ({m0}, {n0}) and b, c of shape ({m0},) at "
                    "every step)")  # fmt: skip
            return self._task_failed(log, k, None, what)
        try:
            check_constraint(task, state, t)
        except KeyboardInterrupt:
            raise
        except BaseException as exc:
            return self._task_failed(log, k, exc)
        return None

    def _task_failed(self, log: RunResult, k: int, exc: BaseException | None,
                     what: str = "") -> ControllerError:  # fmt: skip
        """The error of a run stopped at step ``k`` by the user's constraint (``exc`` what it
        raised: the library's check of its terms, or its own code's exception; ``what`` said
        in place of it). Its log keeps the ``k`` finished steps."""
        where, trace = "", ""
        if exc is not None and not what:
            if isinstance(exc, CobotUKError):  # the check of its terms: what was expected
                what = " ".join(str(exc).split())
            else:
                where = raised_at(exc, type(self.task))
                what = (f"its evaluate raised {one_line(exc)}"
                        + (f" (at {where})" if where else ""))  # fmt: skip
                trace = "".join(traceback.format_exception(exc))
        message = (f"{self.task_owner} failed at t = {k * self.dt:.4f} s (step {k}) under "
                   f"controller {self.controller.name!r} on {self.robot_name!r}: "
                   f"{what}")  # fmt: skip
        return ControllerError(message, result=log.truncated(k, message), where=where,
                               traceback=trace)  # fmt: skip

    def _stopped_at(self, k: int) -> str:
        return (f"controller {self.controller.name!r} on {self.robot_name!r} failed at "
                f"t = {k * self.dt:.4f} s (step {k})")  # fmt: skip

    def _diverged(self, log: RunResult, k: int, t: float, what: str) -> SimulationDivergedError:
        """The error of a run stopped at step ``k``; its log keeps the ``k`` finished steps."""
        message = (f"controller {self.controller.name!r} on {self.robot_name!r} diverged at "
                   f"t = {t:.4f} s (step {k}): {what}")  # fmt: skip
        return SimulationDivergedError(message, result=log.truncated(k, message))


def log_bytes(steps: int, n: int, extra_columns: int = 0) -> int:
    """The memory of the log of ``steps`` control steps of ``n`` joints [bytes]: twelve float64
    columns a joint, ``extra_columns`` more (the controller's diagnostics, an end-effector
    task's rows), one boolean a joint."""
    return 8 * steps * (12 * n + extra_columns) + steps * n


def check_log_bytes(need: int, duration: float, dt: float, max_log_bytes: float,
                    origin: str = "",
                    fields: tuple[str, str] = ("duration", "max_log_bytes")) -> None:  # fmt: skip
    """Refuse a log of ``need`` bytes (a run of ``duration`` [s] at ``dt``; ``origin`` where
    that duration comes from, said after it) beyond ``max_log_bytes``, before anything is
    allocated; ``fields``: what the user sets the duration and the limit with, as the refusal
    names them (a scenario's: ``task.duration_s, --duration``, ``simulation.max_log_gb``)."""
    if need > max_log_bytes:
        duration_field, limit_field = fields
        raise v.InvalidParameterError(
            f"a run of {duration:g} s{origin} at dt = {dt:g} s needs a log of "
            f"{need / 1e9:.2f} GB, more than the {max_log_bytes / 1e9:.2f} GB allowed; shorten "
            f"the run ({duration_field}) or raise {limit_field}"
        )


def command_problem(tau, n: int) -> str | None:
    """What ``tau`` is where a joint torque command of ``n`` joints (a NumPy array of ``n``
    real numbers, shape ``(n,)``) was expected; ``None`` where it is one."""
    if isinstance(tau, np.ndarray):
        if tau.dtype.kind not in "fiu":
            kind = "complex" if tau.dtype.kind == "c" else tau.dtype.name
            return f"an array of {kind} numbers" if tau.dtype.kind == "c" else (
                f"an array of dtype {kind}")  # fmt: skip
        if tau.shape != (n,):
            return f"an array of shape {tau.shape}"
        return None
    if tau is None:
        return "None"
    if isinstance(tau, (list, tuple)):
        return (f"a {type(tau).__name__} of {len(tau)} (np.asarray(..., dtype=float) makes an "
                "array of it)")  # fmt: skip
    if isinstance(tau, (int, float, complex, np.generic)):
        return f"a single number ({type(tau).__name__} {tau!r})"
    return f"a {type(tau).__module__}.{type(tau).__qualname__}"


class SimulationInterruptedError(KeyboardInterrupt):
    """A run stopped by Ctrl-C; ``result`` holds the steps that finished (not completed)."""

    def __init__(self, message: str, result: RunResult | None = None):
        super().__init__(message)
        self.result = result

    def __reduce__(self):
        return (type(self), (str(self), self.result))
