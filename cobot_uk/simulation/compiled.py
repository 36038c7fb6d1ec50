"""The closed loop's fast path: the same step as :meth:`Simulation.run`, in a few compiled calls.

Every control step of the Python path calls a dozen small functions (sensors, nominal model,
controller, constraint, actuator, plant, log, fault checks), each a few microseconds of
interpreter and NumPy overhead on arrays of seven numbers. Here one step is six calls:

1. :func:`_sense` (compiled): the plant's state after the last ``mj_step`` (its friction and
   acceleration), the log's row, the state's fault checks, the encoders, the nominal friction;
2. Pinocchio's ``crba`` and ``nonLinearEffects`` on the measured state (C++);
3. :func:`~cobot_uk.dynamics.model.terms_compiled`: ``Mbar``, ``h`` and the Cholesky check;
4. the controller's compiled law (:meth:`Controller.compiled_law`, in the controller's module);
5. :func:`_actuate` (compiled): the command's fault checks, the joint-module actuator, the
   plant's friction before the step, the log's row;
6. ``mj_step`` (C).

Each component keeps its arithmetic in its own module (``*_compiled`` next to the Python
method it reproduces, in the same order of operations) and its state in its own arrays, which
both paths share: a run on either path leaves every object in the same state and gives the
same log to rounding (tests/test_loop_regression.py, tests/test_compiled_loop.py).

The fast path runs a joint trajectory task (:class:`JointTrajectoryConstraint`) with a
controller that gives a compiled law, the shipped sensors, actuator and friction models, one
plant step per control period, and no per-step constraint check. Everything else (a
controller or constraint of one's own, task-space rows, plant substeps) runs on the Python
path; :func:`why_not_compiled` says why.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pinocchio as pin

from cobot_uk._mujoco import mujoco
from cobot_uk.actuators.joint_module import JointModuleActuator, step_compiled
from cobot_uk.constraints.base import check_constraint
from cobot_uk.constraints.joint_trajectory import JointTrajectoryConstraint
from cobot_uk.controllers.base import Controller
from cobot_uk.controllers.compiled import LoopBuffers
from cobot_uk.controllers.compiled import entry_point as _entry
from cobot_uk.dynamics import model as nominal
from cobot_uk.errors import ModelError
from cobot_uk.sensors.encoder import Encoders, measure_compiled
from cobot_uk.simulation.plant import after_step_compiled, before_step_compiled

OK, NON_FINITE, TOO_FAST, TOO_FAR, RUNAWAY = 0, 1, 2, 3, 4  # what a step's checks found
# a command beyond its limit for torque_fault_s is a fault unless the error fell below this
# share of where it stood when the command went beyond (a saturated step is not a fault)
PROGRESS = 0.9


@numba.njit(cache=True)
def state_fault_compiled(q, qdot, q_ref, max_speed, bound):  # pragma: no cover - compiled
    """The state's checks of a step, on both paths: ``(OK | NON_FINITE | TOO_FAST (a speed
    beyond max_speed) | TOO_FAR (an error beyond bound), the joint)``."""
    for j in range(q.shape[0]):
        if not (math.isfinite(q[j]) and math.isfinite(qdot[j])):
            return NON_FINITE, j
    for j in range(q.shape[0]):
        if abs(qdot[j]) > max_speed:
            return TOO_FAST, j
    for j in range(q.shape[0]):
        if abs(q_ref[j] - q[j]) > bound:
            return TOO_FAR, j
    return OK, -1


@numba.njit(cache=True)
def command_fault_compiled(tau, over_limit):  # pragma: no cover - compiled
    """The command's check of a step, on both paths: -1 a non-finite command, 1 a joint's
    command beyond ``over_limit``, else 0."""
    beyond = 0
    for j in range(tau.shape[0]):
        if not math.isfinite(tau[j]):
            return -1
        if abs(tau[j]) > over_limit[j]:
            beyond = 1
    return beyond


def why_not_compiled(sim) -> str | None:
    """Why ``sim`` runs on the Python path (``None``: it runs compiled)."""
    task = sim.task
    if type(task) is not JointTrajectoryConstraint or task.posture is not None:
        return f"the task is a {type(task).__name__}, not a joint trajectory"
    if sim.measurement is not None or sim.check_every_step:
        return "the task is measured or checked at every step"
    if type(sim.sensors) is not Encoders or type(sim.actuator) is not JointModuleActuator:
        return "the sensors or the actuator are not the shipped ones"
    if sim.plant.compiled_args() is None:
        return "the plant takes several substeps or its friction model has no compiled form"
    if nominal.compiled_args(sim.model) is None:
        return "the nominal model computes frames, reorders joints or has its own friction"
    why = _trajectory_sampled_alike(task.trajectory)
    if why:
        return why
    ctrl = sim.controller
    if type(ctrl).compiled_law is Controller.compiled_law:
        return f"controller {ctrl.name!r} gives no compiled law (its compute runs)"
    if not ctrl.reproduced_by_compiled_law():
        return (f"controller {ctrl.name!r} redefines a method its compiled law reproduces "
                f"({', '.join(ctrl.compiled_reproduces)})")  # fmt: skip
    n = sim.model.n  # the law may still decline the task: ask it, with arrays of the run's shapes
    probe = LoopBuffers(*(np.zeros((1, n)),) * 3, *(np.zeros(n),) * 2, np.zeros((n, n)),
                        *(np.zeros(n),) * 3)  # fmt: skip
    sizes = ctrl.diagnostic_sizes(task)
    if ctrl.compiled_law(task, probe, {k: np.zeros((1, m)) for k, m in sizes.items()}) is None:
        return f"controller {ctrl.name!r} gives no compiled law for this task"
    return None


def _trajectory_sampled_alike(trajectory) -> str | None:
    """Why ``trajectory.sample`` (which the compiled path uses for the whole run) might not be
    what ``evaluate`` gives at each step (``None``: it is): a class that redefines ``_fill``
    or ``evaluate`` below the one whose ``sample`` it inherits, or methods set on the object."""
    from cobot_uk.trajectories.base import Trajectory

    if any(name in vars(trajectory) for name in ("_fill", "evaluate", "sample")):
        return "the trajectory has methods of its own set on the object"
    mro = type(trajectory).__mro__
    owner = next(c for c in mro if "sample" in vars(c))
    for name in ("_fill", "evaluate"):
        defined = next(c for c in mro if name in vars(c))
        if owner is Trajectory:  # the base's sample calls _fill: evaluate must be the base's
            if name == "evaluate" and defined is not Trajectory:
                return f"the trajectory {type(trajectory).__name__} redefines evaluate"
        elif defined is not owner and issubclass(defined, owner):
            return (f"the trajectory {type(trajectory).__name__} redefines {name} below the "
                    f"sample it inherits")  # fmt: skip
    return None


def compiled_law(sim, log, steps: int):
    """``(law, args, reference)``: the controller's compiled step for a run of ``steps`` into
    ``log`` (``law(k, *args)`` is step ``k``; ``reference`` the task's joint reference at
    every step), or ``None`` where it gives none for the task."""
    model, ctrl, task = sim.model, sim.controller, sim.task
    ref = task.trajectory.sample(np.arange(steps) * sim.dt)
    state = model.state
    buffers = LoopBuffers(log.q_ref, log.qdot_ref, np.ascontiguousarray(ref.qddot), state.q,
                          state.qdot, state.M, state.h, state.F, ctrl._tau)  # fmt: skip
    compiled = ctrl.compiled_step(task, buffers, log.diagnostics)
    if compiled is None:
        return None
    return _entry(compiled.law, (0, *compiled.args)), compiled.args, ref


def run_compiled(sim, log, steps: int, progress) -> bool:
    """Fill ``log`` with ``steps`` control steps of ``sim`` (reset already), as the Python
    path does, and return True; raise what it raises, with the log of the finished steps.
    False, having run no step, where the controller gives no compiled law for the task or an
    argument has a type the kernels do not take (a gain set to a number, say): the Python path
    then runs it."""
    plant, model, sensors, actuator = sim.plant, sim.model, sim.sensors, sim.actuator
    dt, task, state = sim.dt, sim.task, model.state
    try:
        compiled = compiled_law(sim, log, steps)
    except numba.core.errors.TypingError:
        return False
    if compiled is None:
        return False
    law, law_args, ref = compiled
    log.q_ref[:] = ref.q
    log.qdot_ref[:] = ref.qdot
    check_constraint(task, model.update(sim.q0, sim.qdot0, 0.0), 0.0)
    M_pin, nle_pin, friction = nominal.compiled_args(model)
    pm, pd = model.pin_model, model.pin_data
    m, d = plant.model, plant.data
    has_disturbance, scale = plant.disturbance_profile(steps)
    before = plant.compiled_args()
    after = plant.after_step_args()
    bound = sim.max_error if sim.max_error is not None else math.inf
    over_limit = sim.max_torque_ratio * actuator.torque_limit
    fault_steps = max(1, round(sim.torque_fault_s / dt))
    fault = np.array([0.0, math.inf])  # steps beyond over_limit in a row, the error then
    tau = sim.controller._tau
    sense_args = (log.q, log.qdot, log.friction, d.qpos, plant.qadr, log.q_ref, sim.max_speed,
                  bound, *after, *sensors.compiled_args(), state.q, state.qdot,
                  *friction)  # fmt: skip
    actuate_args = (tau, over_limit, fault_steps, fault, log.q_ref, log.q, log.qdot,
                    log.tau_cmd, log.tau, log.current, log.current_ref, log.voltage,
                    log.voltage_saturated, has_disturbance, scale, *before,
                    *actuator.compiled_args())  # fmt: skip
    every = max(1, steps // 100)
    crba, nle, mj_step = pin.crba, pin.nonLinearEffects, mujoco.mj_step
    try:  # compiled (or loaded) before the first step, so a type the kernels refuse runs no step
        sense, actuate = _entry(_sense, (0, *sense_args)), _entry(_actuate, (0, *actuate_args))
        terms = _entry(nominal.terms_compiled, (M_pin, nle_pin, state.M, state.h, state.chol))
    except numba.core.errors.TypingError:
        return False
    q, qdot, M, h, chol = state.q, state.qdot, state.M, state.h, state.chol
    k = 0
    try:
        for k in range(steps):
            found, j = sense(k, *sense_args)
            if found:
                raise state_error(sim, log, k, found, j, bound)
            crba(pm, pd, q)
            nle(pm, pd, q, qdot)
            if not terms(M_pin, nle_pin, M, h, chol):
                raise ModelError(f"nominal inertia matrix is not positive definite at q={q}")
            state.t = k * dt
            law(k, *law_args)
            found, j = actuate(k, *actuate_args)
            if found:
                raise _command_error(sim, log, k, found, j, tau, over_limit, fault)
            mj_step(m, d)
            if progress is not None and k % every == 0:
                progress(k / steps)
        k = steps
        after_step_compiled(*after)
        if steps:
            log.friction[steps - 1] = plant.friction_torque
    except KeyboardInterrupt:
        raise sim._interrupted(log, k, steps) from None
    # Gbar, which no compiled law reads, at the last measured state (as the Python path)
    state.G[:] = pin.computeGeneralizedGravity(pm, pd, q)
    return True


def state_error(sim, log, k, found, j, bound):
    """The divergence error of a state check that found something at step ``k`` (both paths;
    the log's row ``k`` holds the state)."""
    q, qdot, t = log.q[k], log.qdot[k], k * sim.dt
    if found == NON_FINITE:
        return sim._diverged(log, k, t, f"the joint state became non-finite: q={q}, qdot={qdot}")
    name = sim.joint_names[j]
    if found == TOO_FAST:
        what = f"joint {name!r} reached {qdot[j]:.4g} rad/s (max_speed {sim.max_speed:g})"
    else:
        err = abs(log.q_ref[k, j] - q[j])
        what = f"joint {name!r}'s tracking error {err:.4g} rad exceeds max_error {bound:g} rad"
    return sim._diverged(log, k, t, what)


def _command_error(sim, log, k, found, j, tau, over_limit, fault):
    t = k * sim.dt
    if found == NON_FINITE:
        return sim._diverged(log, k, t, f"the torque command became non-finite: {tau}")
    return sim._diverged(
        log, k, t, sim._runaway(j, tau, over_limit, fault[1], _joint_error(log.q_ref, log.q, k))
    )


@numba.njit(cache=True)
def _joint_error(q_ref, q, k):  # pragma: no cover - compiled
    """The largest joint error at step ``k`` [rad]."""
    e = 0.0
    for j in range(q.shape[1]):
        e = max(e, abs(q_ref[k, j] - q[k, j]))
    return e


@numba.njit(cache=True)
def _sense(
    k,
    q_log,
    qdot_log,
    friction_log,
    qpos,
    qadr,
    q_ref,
    max_speed,
    bound,
    qvel,
    dadr,
    f,
    slope,
    v0,
    timestep,
    friction_torque,
    qddot,
    ideal,
    quantise,
    quantum,
    offset,
    alpha,
    dt,
    q_prev,
    q_meas,
    qdot_est,
    state_q,
    state_qdot,
    kind,
    params,
    damping,
    nominal_slope,
    F,
):  # pragma: no cover - compiled
    """Step ``k`` up to the nominal model: (what the checks found, the joint)."""
    n = qadr.shape[0]
    if k > 0:
        after_step_compiled(qvel, dadr, f, slope, v0, timestep, friction_torque, qddot)
        friction_log[k - 1] = friction_torque
    q, qdot = q_log[k], qdot_log[k]
    for j in range(n):
        q[j] = qpos[qadr[j]]
        qdot[j] = qvel[dadr[j]]
    found, j = state_fault_compiled(q, qdot, q_ref[k], max_speed, bound)
    if found:
        return found, j
    measure_compiled(q, qdot, ideal, quantise, quantum, offset, alpha, dt, q_prev, q_meas,
                     qdot_est)  # fmt: skip
    state_q[:] = q_meas
    state_qdot[:] = qdot_est
    nominal.friction_compiled(state_qdot, kind, params, damping, nominal_slope, F)
    return OK, -1


@numba.njit(cache=True)
def _actuate(
    k,
    tau,
    over_limit,
    fault_steps,
    fault,
    q_ref,
    q_log,
    qdot_log,
    tau_log,
    tau_out_log,
    current_log,
    current_ref_log,
    voltage_log,
    saturated_log,
    has_disturbance,
    scale,
    qvel,
    qfrc,
    damping,
    dadr,
    base_damping,
    kind,
    params,
    reversal,
    qddot,
    f,
    slope,
    v0,
    dist_amp,
    dist_torque,
    drive_gain,
    i_max,
    a_params,
    substeps,
    h,
    z,
    xi,
    out,
    sat,
    i_ref,
):  # pragma: no cover - compiled
    """Step ``k`` from the command on: (what the checks found, the joint)."""
    n = tau.shape[0]
    beyond = command_fault_compiled(tau, over_limit)
    if beyond < 0:
        return NON_FINITE, -1
    if beyond:  # a runaway: beyond the limit for fault_steps without the error falling
        fault[0] += 1.0
        if fault[0] == 1.0:
            fault[1] = _joint_error(q_ref, q_log, k)
        elif fault[0] >= fault_steps:
            err = _joint_error(q_ref, q_log, k)
            if err < PROGRESS * fault[1]:
                fault[0], fault[1] = 0.0, err
            else:
                worst, jmax = -1.0, 0
                for j in range(n):
                    r = abs(tau[j]) / over_limit[j]
                    if r > worst:
                        worst, jmax = r, j
                return RUNAWAY, jmax
    else:
        fault[0] = 0.0
    step_compiled(tau, qdot_log[k], drive_gain, i_max, a_params, substeps, h, z, xi, out, sat,
                  i_ref)  # fmt: skip
    before_step_compiled(out[0], has_disturbance, scale[k], qvel, qfrc, damping, dadr,
                         base_damping, kind, params, reversal, qddot, f, slope, v0, dist_amp,
                         dist_torque)  # fmt: skip
    tau_log[k] = tau
    tau_out_log[k] = out[0]
    current_log[k] = out[1]
    current_ref_log[k] = i_ref
    voltage_log[k] = out[2]
    saturated_log[k] = sat
    return OK, -1
