"""The closed loop: sensors -> nominal model -> controller -> actuator -> MuJoCo, at 1 kHz."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from cobot_uk import validation as v
from cobot_uk.actuators.joint_module import JointModuleActuator
from cobot_uk.constraints.base import Constraint, check_constraint, check_dimensions
from cobot_uk.controllers.base import Controller
from cobot_uk.dynamics.model import NominalModel
from cobot_uk.errors import SimulationDivergedError
from cobot_uk.sensors.encoder import Encoders
from cobot_uk.simulation.measurement import TaskMeasurement
from cobot_uk.simulation.plant import MujocoPlant
from cobot_uk.simulation.result import RunResult


class Simulation:
    """One controller on one plant; :meth:`run` returns a :class:`RunResult`.

    A state or command that becomes non-finite, or a joint speed above ``max_speed`` [rad/s],
    stops the run with :class:`SimulationDivergedError`, whose ``result`` holds the log up to
    that step.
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
    ):
        self.robot_name = robot_name
        self.joint_names = tuple(joint_names)
        self.plant = plant
        self.actuator = actuator
        self.model = model
        self.controller = controller
        self.task = task
        # no sensor model given: the controllers see the exact state
        self.sensors = sensors or Encoders(actuator.modules, dt, ideal=True)
        self.q0 = v.vector("q0", q0, len(self.joint_names))
        self.qdot0 = np.zeros_like(self.q0) if qdot0 is None else v.vector("qdot0", qdot0)
        self.dt = v.positive("dt", dt)
        self.max_speed = v.positive("max_speed", max_speed)
        self.measurement = measurement  # an end-effector task, measured on the true state
        # the task's shapes are checked at the first step; every step as well if asked (debug)
        self.check_every_step = bool(check_every_step)
        if abs(plant.timestep * plant.substeps - self.dt) > 1e-12:
            raise v.InvalidParameterError(
                f"plant timestep x substeps ({plant.timestep:g} x {plant.substeps}) must equal "
                f"the control period dt = {self.dt:g}"
            )

    def effective_gains(self) -> dict:
        """The controller's gains, with the constraint rate ``kappa`` for ``uk-*`` controllers."""
        gains = self.controller.gains.as_dict()
        if self.controller.follows_constraint and hasattr(self.task, "kappa"):
            kappa = self.task.kappa
            gains["kappa"] = float(kappa[0]) if np.all(kappa == kappa[0]) else kappa.tolist()
        return gains

    def run(self, duration: float, progress: Callable[[float], None] | None = None) -> RunResult:
        duration = v.positive("duration", duration)
        steps = round(duration / self.dt)
        ctrl, task, plant, actuator, model = (
            self.controller,
            self.task,
            self.plant,
            self.actuator,
            self.model,
        )
        check_dimensions(task, len(self.joint_names))  # before the log is sized from it
        has_ref = task.joint_reference(0.0) is not None
        log = RunResult.allocate(
            ctrl.name,
            self.robot_name,
            self.joint_names,
            self.dt,
            steps,
            ctrl.diagnostic_sizes(task),
            has_reference=has_ref,
        )
        measure = self.measurement
        if measure is not None:
            log.task = measure.allocate(steps)
        plant.reset(self.q0, self.qdot0)
        sensors = self.sensors
        sensors.reset(self.q0, self.qdot0)
        actuator.reset()
        ctrl.reset()
        every = max(1, steps // 100)
        diag = log.diagnostics
        max_speed = self.max_speed
        for k in range(steps):
            t = k * self.dt
            q, qdot = plant.q, plant.qdot
            log.q[k] = q
            log.qdot[k] = qdot
            # a NaN speed fails the comparison too
            if not (math.isfinite(float(q.sum())) and np.abs(qdot).max() <= max_speed):
                raise self._diverged(log, k, t, "joint state", q, qdot)
            if measure is not None:
                measure.record(log.task, k, q, qdot, t)
            state = model.update(*sensors.measure(q, qdot), t)
            if k == 0 or self.check_every_step:
                check_constraint(task, state, t)
            tau_cmd = ctrl.compute(state, t, task)
            if not math.isfinite(float(tau_cmd.sum())):
                log.tau_cmd[k] = tau_cmd
                raise self._diverged(log, k, t, "torque command", tau_cmd, None)
            out = actuator.step(tau_cmd, qdot)  # the motor turns at the true speed
            plant.step(out.tau)
            if has_ref:
                ref = task.joint_reference(t)
                log.q_ref[k] = ref.q
                log.qdot_ref[k] = ref.qdot
            log.tau_cmd[k] = tau_cmd
            log.tau[k] = out.tau
            log.current[k] = out.i_q
            log.current_ref[k] = out.i_q_ref
            log.voltage[k] = out.u_q
            log.voltage_saturated[k] = out.voltage_saturated
            log.friction[k] = plant.friction_torque
            if diag:
                for name, value in ctrl.diagnostics().items():
                    diag[name][k] = value
            if progress is not None and k % every == 0:
                progress(k / steps)
        if progress is not None:
            progress(1.0)
        return log

    def _diverged(
        self, log: RunResult, k: int, t: float, what: str, a, b
    ) -> SimulationDivergedError:
        detail = f"{a}" if b is None else f"q={a}, qdot={b}"
        message = (
            f"controller {self.controller.name!r} on {self.robot_name!r}: {what} became "
            f"non-finite or absurd (|qdot| > {self.max_speed:g} rad/s) at t = {t:.4f} s: {detail}"
        )
        return SimulationDivergedError(message, result=log.truncated(k + 1, message))
