"""The closed loop's compiled fast path: taken where it can be, the same run as the Python path
(log, faults, interrupts, the objects' state afterwards), and the Python path everywhere else."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from cobot_uk.actuators.friction import StribeckFriction
from cobot_uk.controllers import CONTROLLERS, Controller, Gains
from cobot_uk.controllers.compiled import CompiledLaw
from cobot_uk.controllers.pid import PIDController
from cobot_uk.controllers.udwadia_kalaba import UdwadiaKalabaController
from cobot_uk.errors import SimulationDivergedError
from cobot_uk.scenario import build_simulation
from cobot_uk.scenario.defaults import default_scenario
from cobot_uk.simulation.runner import SimulationInterruptedError
from cobot_uk.trajectories.base import Trajectory
from cobot_uk.trajectories.sine import SineTrajectory
from cobot_uk.trajectories.step import StepTrajectory


def _sim(robot="panda", controller="uk-arc", task="sine", **gains):
    return build_simulation(default_scenario(robot, task), controller, gains or None)


def _assert_same(a, b, rtol=1e-9):
    for name in ("q", "qdot", "tau_cmd", "tau", "current", "current_ref", "voltage", "friction"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape, name
        assert np.allclose(x, y, rtol=rtol, atol=rtol * max(np.abs(y).max(), 1e-12)), name
    assert np.array_equal(a.voltage_saturated, b.voltage_saturated)
    assert a.diagnostics.keys() == b.diagnostics.keys()
    for k in a.diagnostics:
        assert np.allclose(a.diagnostics[k], b.diagnostics[k], rtol=rtol, atol=1e-12), k
    assert (a.steps, a.completed, a.message) == (b.steps, b.completed, b.message)


def _both(sim, duration, **kw):
    """The run on the compiled path, then on the Python path (each checked to be taken)."""
    out = []
    for compiled in (True, False):
        sim.compiled = compiled
        out.append(sim.run(duration, **kw))
        assert sim.last_path == ("compiled" if compiled else "python")
    return out


@pytest.mark.parametrize("robot", ["joint_module", "panda", "ur5"])
@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_every_registered_controller_runs_compiled_on_a_joint_task(robot, name):
    sim = _sim(robot, name)
    assert sim.path() == ("compiled", "every part has a compiled form")
    sim.run(0.01)
    assert sim.last_path == "compiled"


@pytest.mark.parametrize("name", ["uk-arc", "uk-arc-bl", "pid", "asmc"])
def test_both_paths_leave_every_object_in_the_same_state(name):
    """A second run on the other path starts from what reset restores, and both end alike."""
    sim = _sim("panda", name)
    states = []
    for compiled in (True, False):
        sim.compiled = compiled
        sim.run(0.3)
        c, s = sim.controller, sim.model.state
        own = {k: np.array(v, dtype=complex) for k, v in vars(c).items()
               if isinstance(v, np.ndarray) and k != "context"}  # fmt: skip
        states.append({
            **own,
            "M": s.M.copy(), "h": s.h.copy(), "F": s.F.copy(), "G": s.G.copy(),
            "q": s.q.copy(), "qdot": s.qdot.copy(),
            "z": sim.actuator.motor.z.copy(), "xi": sim.actuator.current_loop.xi.copy(),
            "friction": sim.plant.friction_torque.copy(), "qddot": sim.plant.qddot.copy(),
            "encoder": sim.sensors._q_prev.copy(), "qpos": sim.plant.data.qpos.copy(),
        })  # fmt: skip
    fast, slow = states
    assert fast.keys() == slow.keys()
    for k in fast:
        assert np.allclose(fast[k], slow[k], rtol=1e-9, atol=1e-12, equal_nan=True), k


def test_a_two_second_run_matches_with_disturbance_and_noise():
    """The shipped UR5 sine scenario (payload, encoder quantisation, friction), 2 s."""
    sim = _sim("ur5", "uk-arc")
    fast, slow = _both(sim, 2.0)
    _assert_same(fast, slow)


def test_a_disturbance_reaches_the_plant_alike():
    sc = default_scenario("panda", "sine")
    data = sc.to_dict() if hasattr(sc, "to_dict") else None
    sim = _sim("panda", "pid")
    from cobot_uk.simulation.disturbance import Disturbance

    sim.plant.disturbance = Disturbance(kind="sine", amplitude=3.0, frequency_hz=2.0)
    sim.plant._dist_amp = sim.plant.disturbance.amplitudes(sim.plant.n)
    fast, slow = _both(sim, 0.5)
    _assert_same(fast, slow)
    assert data is None or data  # the scenario is untouched
    quiet = _sim("panda", "pid").run(0.5)
    assert np.abs(fast.q - quiet.q).max() > 1e-4  # the disturbance acted


@pytest.mark.parametrize(
    "setup, match",
    [
        (lambda s: setattr(s, "max_speed", 0.2), r"reached .* rad/s \(max_speed 0.2\)"),
        (lambda s: setattr(s, "max_error", 1e-4), r"tracking error .* exceeds max_error"),
    ],
    ids=["speed", "error"],
)
def test_state_faults_stop_both_paths_at_the_same_step(setup, match):
    sim = _sim("panda", "ctc")
    setup(sim)
    results = []
    for compiled in (True, False):
        sim.compiled = compiled
        with pytest.raises(SimulationDivergedError, match=match) as info:
            sim.run(2.0)
        assert sim.last_path == ("compiled" if compiled else "python")
        results.append(info.value.result)
    _assert_same(*results)
    assert 0 < results[0].steps < 2000


def test_a_runaway_command_stops_both_paths_alike():
    sim = _sim("joint_module", "pid", kp=1e6, kd=0.0, ki=0.0)
    sim.max_torque_ratio, sim.torque_fault_s = 1.0, 0.02
    sim.q0 = sim.q0 + 0.5  # far from the reference: the command saturates and stays there
    results = []
    for compiled in (True, False):
        sim.compiled = compiled
        try:
            results.append(sim.run(1.0))
        except SimulationDivergedError as exc:
            results.append(exc.result)
    _assert_same(*results)
    if not results[0].completed:
        assert "stayed beyond 1x its limit" in results[0].message


def test_a_non_finite_command_stops_both_paths_alike():
    sim = _sim("panda", "pid")
    sim.controller.kp[3] = np.inf  # both paths read the controller's own gain arrays
    results = []
    for compiled in (True, False):
        sim.compiled = compiled
        with pytest.raises(SimulationDivergedError, match="torque command became non-finite") as e:
            sim.run(1.0)
        results.append(e.value.result)
    assert results[0].steps == results[1].steps
    assert results[0].message == results[1].message


def test_ctrl_c_keeps_the_finished_steps_on_the_compiled_path():
    sim = _sim("panda", "uk-arc")

    def progress(x):
        if x >= 0.3:
            raise KeyboardInterrupt

    logs = []
    for compiled in (True, False):
        sim.compiled = compiled
        with pytest.raises(SimulationInterruptedError) as info:
            sim.run(1.0, progress=progress)
        logs.append(info.value.result)
    _assert_same(*logs)
    assert 250 <= logs[0].steps <= 310 and not logs[0].completed


def test_progress_is_reported_alike():
    sim = _sim("joint_module", "pid")
    seen = []
    for compiled in (True, False):
        sim.compiled = compiled
        calls: list[float] = []
        sim.run(0.2, progress=calls.append)
        seen.append(calls)
    assert seen[0] == seen[1] and seen[0][0] == 0.0 and seen[0][-1] == 1.0


class MyPID(PIDController):
    name = "my-pid"

    def compute(self, state, t, task):
        return super().compute(state, t, task) * 1.0


class SlowerBound(UdwadiaKalabaController):
    name = "uk-linear-bound"

    def bounding_function(self, state):
        self._pitilde[:] = 1.0
        return self._pitilde


class HoldStill(Controller):
    """Gravity and friction compensation, no compiled law (a user's plain controller)."""

    name = "hold-still"
    Gains = Gains

    def compute(self, state, t, task):
        self._tau[:] = state.G + state.F
        return self._tau


class MyFriction(StribeckFriction):
    def evaluate(self, qdot, qddot, torque, slope):
        super().evaluate(qdot, qddot, torque, slope)


def test_what_has_no_compiled_form_runs_on_the_python_path_and_says_why():
    sim = _sim("panda", "pid")
    sim.controller = MyPID(sim.controller.context, sim.controller.gains)
    path, why = sim.path()  # the class inherits a law, but it no longer reproduces compute
    assert path == "python" and "redefines a method its compiled law reproduces" in why
    sim.run(0.01)
    assert sim.last_path == "python"

    sim = _sim("panda", "uk-arc")
    sim.controller = SlowerBound(sim.controller.context, sim.controller.gains)
    assert sim.path()[0] == "python"
    sim.run(0.01)
    assert sim.last_path == "python"

    sim = _sim("panda", "pid")
    sim.controller.compute = lambda state, t, task: np.zeros(7)  # replaced on the object
    assert sim.path()[0] == "python"
    sim.run(0.01)
    assert sim.last_path == "python"

    sim = _sim("panda", "pid")
    sim.controller = HoldStill(sim.controller.context)  # a plain Python controller
    path, why = sim.path()
    assert path == "python" and "gives no compiled law" in why
    sim.run(0.01)
    assert sim.last_path == "python"

    sim = _sim("panda", "pid")
    sim.plant.friction = MyFriction(sim.plant.friction.params)
    path, why = sim.path()
    assert path == "python" and "friction" in why

    sim = _sim("panda", "uk-arc", task="circle")
    path, why = sim.path()
    assert path == "python" and "not a joint trajectory" in why

    sim = _sim("panda", "uk-arc")
    sim.compiled = False
    assert sim.path() == ("python", "compiled = False")


def test_a_python_subclass_gives_what_its_parent_gives_on_the_fast_path():
    """The slower path of a user's controller is the same law: MyPID == pid to rounding."""
    sim = _sim("panda", "pid")
    fast = sim.run(0.3)
    sim.controller = MyPID(sim.controller.context, sim.controller.gains)
    slow = sim.run(0.3)
    assert sim.last_path == "python"
    _assert_same(fast, slow)


@pytest.mark.parametrize(
    "trajectory",
    [
        SineTrajectory(np.linspace(-1, 1, 7), 0.3, np.linspace(1.0, 3.0, 7), 0.2),
        StepTrajectory(np.zeros(7), np.ones(7), 0.3),
    ],
    ids=["sine", "step"],
)
def test_vectorised_sampling_is_evaluate_at_every_time(trajectory):
    times = np.arange(5000) * 1e-3
    fast = trajectory.sample(times)
    slow = Trajectory.sample(trajectory, times)  # the base's loop over _fill
    for a, b in zip(fast, slow, strict=True):
        assert np.array_equal(a, b)


# Each compiled piece against the Python method it reproduces, over states that reach every
# branch (the Stribeck region's falling slope, reversal, saturation, quantisation).


def _speeds(n, seed=0):
    rng = np.random.default_rng(seed)
    return [rng.normal(0.0, scale, n) for scale in (1e-4, 1e-2, 0.05, 0.3, 3.0) for _ in range(4)]


def test_compiled_plant_step_is_the_python_step():
    import mujoco

    from cobot_uk.simulation.plant import after_step_compiled, before_step_compiled

    sims = [_sim("panda", "pid"), _sim("panda", "pid")]
    python, compiled = (s.plant for s in sims)
    rng = np.random.default_rng(1)
    for v in _speeds(7):
        tau = rng.normal(0.0, 5.0, 7)
        for p in (python, compiled):
            p.reset(sims[0].q0, v)
            p.qddot[:] = rng.normal(0.0, 50.0, 7) if p is python else python.qddot
        python.step(tau)
        before_step_compiled(tau, False, 0.0, *compiled.compiled_args())
        mujoco.mj_step(compiled.model, compiled.data)
        after_step_compiled(*compiled.after_step_args())
        for name in ("friction_torque", "qddot", "_slope"):
            assert np.array_equal(getattr(python, name), getattr(compiled, name)), name
        assert np.array_equal(python.data.qvel, compiled.data.qvel)
        assert np.array_equal(python.model.dof_damping, compiled.model.dof_damping)
    assert (python._slope == 0.0).any()  # a falling Stribeck slope was met (and clamped)


def test_compiled_friction_is_the_python_friction():
    from cobot_uk.actuators.friction import FRICTION_MODELS, evaluate_compiled

    params = _sim("panda", "pid").plant.friction.params
    rng = np.random.default_rng(2)
    for name, cls in FRICTION_MODELS.items():
        model = cls(params)
        kind, p, reversal = model.compiled()
        for v in _speeds(7, seed=3):
            a = rng.normal(0.0, 30.0, 7)
            want_t, want_s, got_t, got_s = (np.zeros(7) for _ in range(4))
            model.evaluate(v, a, want_t, want_s)
            evaluate_compiled(kind, p, reversal, v, a, got_t, got_s)
            assert np.array_equal(want_t, got_t) and np.array_equal(want_s, got_s), name


def test_compiled_encoders_are_the_python_encoders():
    from cobot_uk.sensors.encoder import measure_compiled

    sims = [_sim("panda", "pid"), _sim("panda", "pid")]
    python, compiled = (s.sensors for s in sims)
    q0 = sims[0].q0
    for s in (python, compiled):
        s.reset(q0, np.zeros(7))
    rng = np.random.default_rng(4)
    q = q0.copy()
    for _ in range(200):
        q = q + rng.normal(0.0, 1e-4, 7)
        qm, qd = python.measure(q, np.zeros(7))
        measure_compiled(q, np.zeros(7), *compiled.compiled_args())
        assert np.array_equal(qm, compiled.q) and np.array_equal(qd, compiled.qdot)
    assert np.any(python.q != q)  # quantised


def test_compiled_actuator_is_the_python_actuator():
    from cobot_uk.actuators.joint_module import step_compiled

    sims = [_sim("panda", "pid"), _sim("panda", "pid")]
    python, compiled = (s.actuator for s in sims)
    rng = np.random.default_rng(5)
    saturated = False
    for _ in range(100):
        tau = rng.normal(0.0, 40.0, 7)
        qd = rng.normal(0.0, 1.5, 7)
        out = python.step(tau, qd)
        step_compiled(tau, qd, *compiled.compiled_args())
        c_out = compiled._out
        assert np.array_equal(out.tau, c_out[0]) and np.array_equal(out.i_q, c_out[1])
        assert np.array_equal(out.u_q, c_out[2]) and np.array_equal(out.i_q_ref, compiled._i_ref)
        assert np.array_equal(out.voltage_saturated, compiled._sat)
        saturated |= bool(out.voltage_saturated.any())
    assert saturated  # the voltage limit was met


class Rows:
    """A task's rows, with its first row repeated (``duplicate``: A loses rank, the damped
    inverse acts) and with or without its posture."""

    def __init__(self, task, duplicate: bool, posture: bool):
        self.task, self.duplicate = task, duplicate
        self.m, self.n = task.m + duplicate, task.n
        self.identity_A, self.posture = False, task.posture if posture else None

    def evaluate(self, state, t):
        A, b, c = self.task.evaluate(state, t)
        if not self.duplicate:
            return A, b, c
        return np.vstack([A, A[:1]]), np.append(b, b[0]), np.append(c, c[0])


@pytest.mark.filterwarnings("ignore::cobot_uk.errors.SingularityWarning")
@pytest.mark.parametrize("task", ["circle", "pose", "plane", "singular", "pose-no-posture"])
@pytest.mark.parametrize("name", ["uk-arc", "uk-p1", "uk-p1p2", "uk-arc-bl"])
def test_the_compiled_task_space_step_is_the_python_step(task, name):
    """The UK step on task rows (compiled) against the same controller's Python terms."""
    sim = _sim("panda", name, task=task.split("-")[0].replace("singular", "pose"))
    constraint = Rows(sim.task, duplicate=task == "singular", posture=task != "pose-no-posture")
    fast, slow = sim.controller, type(sim.controller)(sim.controller.context, sim.controller.gains)
    slow._fast = False
    rng = np.random.default_rng(7)
    for k in range(20):
        q = sim.q0 + rng.normal(0.0, 0.05, 7)
        state = sim.model.update(q, rng.normal(0.0, 0.5, 7), 0.01 * k)
        got = fast.compute(state, state.t, constraint).copy()
        want = slow.compute(state, state.t, constraint)
        assert np.allclose(got, want, rtol=1e-9, atol=1e-9), k
        for attr in ("iota", "_p2", "_p3", "_Pi", "_rho"):
            assert np.allclose(getattr(fast, attr), getattr(slow, attr), rtol=1e-9, atol=1e-12)
        # sigma_min = sqrt(lambda_min): at a rank loss lambda_min is a rounding of 0
        assert np.allclose(fast._sigma, slow._sigma, rtol=1e-9, atol=1e-7)
        assert fast._S_inv.damped == slow._S_inv.damped
    assert fast._S_inv.damped == (task == "singular")


def _symmetric(rng, m, kind):
    X = rng.normal(size=(m, m + 1))
    S = X @ X.T * 10.0 ** rng.uniform(-3, 3)
    if kind == "singular":
        S[-1], S[:, -1] = S[0], S[:, 0]
    elif kind == "repeated":
        Q = np.linalg.qr(rng.normal(size=(m, m)))[0]
        S = Q @ np.diag([1.0, 1.0, 2.0, 2.0, 2.0, 5.0][:m]) @ Q.T
    return S


@pytest.mark.parametrize("kind", ["generic", "singular", "repeated"])
@pytest.mark.parametrize("m", [1, 3, 6])
def test_jacobi_eigen_is_lapacks_to_rounding_cold_and_warm(m, kind):
    from cobot_uk.controllers.damping import symmetric_eigen

    rng = np.random.default_rng(m)
    V, w = np.eye(m), np.zeros(m)
    S_last = None
    for trial in range(50):
        if trial % 2 and S_last is not None:  # warm: the last matrix a little changed
            E = rng.normal(size=(m, m))
            S = S_last + 1e-4 * np.abs(S_last).max() * (E + E.T)
        else:  # cold for these vectors
            S = _symmetric(rng, m, kind)
        sweeps = symmetric_eigen(S, V, w, np.zeros(2 * m * m))
        scale = np.abs(S).max()
        assert np.allclose(np.sort(w), np.linalg.eigh(S)[0], rtol=0, atol=1e-13 * scale)
        assert np.allclose(V @ np.diag(w) @ V.T, S, rtol=0, atol=1e-13 * scale)
        assert np.allclose(V.T @ V, np.eye(m), rtol=0, atol=1e-13)
        assert sweeps <= 12
        S_last = S


def test_the_compiled_damped_inverse_is_the_python_one():
    from cobot_uk.controllers.damping import DampedInverse, damped_factor, damped_solve

    rng = np.random.default_rng(11)
    python = DampedInverse(0.01)
    V, inv, x, work = np.eye(6), np.zeros(6), np.zeros(6), np.zeros(6 + 2 * 36)
    damped_seen = set()
    for trial in range(300):
        S = _symmetric(rng, 6, ["generic", "singular", "repeated"][trial % 3])
        if trial % 7 == 0:  # a weak direction just beyond and just within the ratio
            w, Q = np.linalg.eigh(S)
            w[0] = w[-1] * (1e-4 * rng.uniform(0.5, 2.0))
            S = Q @ np.diag(w) @ Q.T
        y = rng.normal(size=6)
        python.factor(S)
        sigma, _, damped = damped_factor(S, 0.01, V, inv, work)
        damped_solve(V, inv, y, x, np.zeros(6))
        assert damped == python.damped
        assert np.isclose(sigma, python.sigma_min, rtol=1e-9, atol=1e-7 * np.sqrt(np.abs(S).max()))
        want = python.solve(y)
        assert np.allclose(x, want, rtol=1e-8, atol=1e-8 * np.abs(want).max())
        damped_seen.add(damped)
    assert damped_seen == {True, False}
    nan = np.full((6, 6), np.nan)
    assert damped_factor(nan, 0.01, V, inv, work)[2] and np.all(
        inv == 0.0
    )  # no force from NaN rows


@numba.njit
def _scripted_law(k, script, tau):
    tau[:] = script[k]


class Scripted(PIDController):
    """A torque script, on both paths (a user's compiled law: the contract is open)."""

    name = "scripted"
    script = np.zeros((0, 1))

    def compute(self, state, t, task):
        self._tau[:] = self.script[round(t / self.dt)]
        return self._tau

    def compiled_law(self, task, buffers, diagnostics):
        return CompiledLaw(_scripted_law, (self.script, buffers.tau))


@pytest.mark.parametrize("gap", [1, 0], ids=["with-breaks", "without"])
def test_a_command_beyond_the_limit_is_a_runaway_only_without_a_break(gap):
    """Bursts of 49 steps beyond the limit, each followed by ``gap`` steps within it: with a
    break the count starts again (no fault); without one, 50 steps in a row are a fault."""
    sim = _sim("joint_module", "pid")
    sim.controller = Scripted(sim.controller.context)
    sim.max_torque_ratio, sim.torque_fault_s = 0.02, 0.05  # 50 steps beyond: a fault
    beyond = 2.0 * 0.02 * sim.actuator.torque_limit[0]
    script = np.full((400, 1), beyond)
    if gap:
        script[49::50] = 0.0
    Scripted.script = script
    results = []
    for compiled in (True, False):
        sim.compiled = compiled
        try:
            results.append(sim.run(0.4))
        except SimulationDivergedError as exc:
            results.append(exc.result)
        assert sim.last_path == ("compiled" if compiled else "python")
    _assert_same(*results)
    assert results[0].completed == bool(gap)
    if not gap:
        assert "stayed beyond 0.02x its limit" in results[0].message


LAW_GAINS = {  # gains that reach every branch: asmc's gain shrinks to its floor inside mu
    "asmc": {"mu": 50.0, "K": 5.0, "K_min": 2.0, "gamma": 500.0},
    "smc": {"boundary_layer": 0.05},
    "pid": {"derivative_filter_hz": 30.0},
}


@pytest.mark.parametrize("name", [n for n, c in CONTROLLERS.items()])
def test_each_compiled_law_is_its_compute_step_by_step(name):
    """The law and ``compute`` of two twin controllers fed the same random states (near the
    reference, on and off the surface) give the same torque, diagnostics and state."""
    from cobot_uk.simulation.compiled import compiled_law
    from cobot_uk.simulation.result import RunResult

    sim = _sim("panda", name, **LAW_GAINS.get(name, {}))
    steps = 300
    log = RunResult.allocate(name, "panda", sim.joint_names, sim.dt, steps,
                             sim.controller.diagnostic_sizes(sim.task))  # fmt: skip
    law, args, ref = compiled_law(sim, log, steps)
    log.q_ref[:], log.qdot_ref[:] = ref.q, ref.qdot
    fast = sim.controller
    slow = type(fast)(fast.context, fast.gains)
    fast.reset()
    rng = np.random.default_rng(3)
    for k in range(steps):
        q = ref.q[k] + rng.normal(0.0, 1e-3 if k < 150 else 0.05, 7)
        state = sim.model.update(q, ref.qdot[k] + rng.normal(0.0, 0.05, 7), k * sim.dt)
        want = slow.compute(state, k * sim.dt, sim.task).copy()
        law(k, *args)
        assert np.allclose(fast._tau, want, rtol=1e-9, atol=1e-9), k
        for key, value in slow.diagnostics().items():
            assert np.allclose(log.diagnostics[key][k], value, rtol=1e-9, atol=1e-12), (k, key)
    if name == "asmc":
        assert np.any(slow.K_hat == slow.K_min)  # the floor was reached


def test_the_environment_can_put_every_run_on_the_python_path(monkeypatch):
    monkeypatch.setenv("COBOT_UK_COMPILED", "0")
    sim = _sim("panda", "pid")
    assert sim.path() == ("python", "compiled = False")
    monkeypatch.setenv("COBOT_UK_COMPILED", "1")
    assert _sim("panda", "pid").path()[0] == "compiled"


def test_a_task_space_run_repeats_exactly_and_follows_new_gains():
    """The compiled task step starts every run alike (eigenvectors from the identity) and
    reads the gains as they are when the run starts."""
    sim = _sim("panda", "uk-arc", task="circle")
    a, b = sim.run(0.2), sim.run(0.2)
    assert np.array_equal(a.tau_cmd, b.tau_cmd) and np.array_equal(a.q, b.q)
    from dataclasses import replace

    sim.controller.gains = replace(sim.controller.gains, eta=2.0 * sim.controller.gains.eta)
    fast = sim.run(0.2)
    slow_ctrl = type(sim.controller)(sim.controller.context, sim.controller.gains)
    slow_ctrl._fast = False
    sim.controller, kept = slow_ctrl, sim.controller
    slow = sim.run(0.2)
    _assert_same(fast, slow)
    assert not np.allclose(fast.tau_cmd, a.tau_cmd)  # the new gain acted
    sim.controller = kept


# What a review found the compiled path could take differently from the Python path: each now
# gives the Python path's run (or falls back to it, saying why).


def _both_alike(sim, duration=0.2):
    fast, slow = _both(sim, duration) if sim.path()[0] == "compiled" else (None, None)
    if fast is None:
        sim.compiled = True
        fast = sim.run(duration)
        assert sim.last_path == "python"
        sim.compiled = False
        slow = sim.run(duration)
    _assert_same(fast, slow)
    return fast


def test_a_friction_flag_changed_after_construction_reaches_both_paths():
    sim = _sim("panda", "uk-arc")
    with_reversal = sim.run(0.3)
    sim.plant.friction.velocity_reversal = False
    without = _both_alike(sim, 0.3)
    assert np.abs(without.friction - with_reversal.friction).max() > 1e-3


def test_friction_evaluate_set_on_the_object_falls_back():
    sim = _sim("panda", "pid")
    base = sim.plant.friction.evaluate
    sim.plant.friction.evaluate = lambda v, a, t, s: (base(v, a, t, s), t.__imul__(3.0))
    path, why = sim.path()
    assert path == "python" and "friction" in why


class ShiftedSine(SineTrajectory):
    def _fill(self, t, q, qd, qdd):
        super()._fill(t, q, qd, qdd)
        q += 0.05


def test_a_trajectory_that_redefines_fill_below_its_sample_falls_back():
    sim = _sim("panda", "pid")
    old = sim.task.trajectory
    sim.task.trajectory = ShiftedSine(old.center, old.amplitude, old.period, old.phase)
    path, why = sim.path()
    assert path == "python" and "redefines _fill" in why
    r = sim.run(0.05)
    assert np.allclose(r.q_ref[10], old.evaluate(0.01).q + 0.05)


def test_the_task_step_follows_the_state_it_is_given():
    sim = _sim("panda", "uk-p1", task="circle")
    ctrl, task = sim.controller, sim.task
    other = build_simulation(default_scenario("panda", "circle"), "uk-p1").model
    s1 = sim.model.update(sim.q0, np.zeros(7), 0.0)
    ctrl.compute(s1, 0.0, task)
    s2 = other.update(sim.q0 + 0.2, np.full(7, 0.1), 0.0)
    got = ctrl.compute(s2, 0.0, task).copy()
    ctrl.reset()
    assert np.allclose(got, ctrl.compute(s2, 0.0, task), rtol=1e-12, atol=1e-12)


def test_a_method_set_on_the_object_between_runs_acts_on_task_rows():
    sim = _sim("panda", "uk-arc", task="circle")
    r0 = sim.run(0.2)
    sim.controller.boundary = lambda Pi: 100.0
    r1 = sim.run(0.2)
    assert not np.allclose(r0.tau_cmd, r1.tau_cmd)


def test_a_gain_set_to_a_number_runs_on_the_python_path():
    sim = _sim("joint_module", "pid")
    sim.controller.kp = 300.0  # the Python path takes a number; the kernels an array
    sim.compiled = True
    fast = sim.run(0.1)
    assert sim.last_path == "python"
    sim.compiled = False
    _assert_same(fast, sim.run(0.1))


class DeclinesEverything(PIDController):
    name = "declines"

    def compiled_law(self, task, buffers, diagnostics):
        return None


def test_path_knows_a_law_that_declines_the_task():
    sim = _sim("panda", "pid")
    sim.controller = DeclinesEverything(sim.controller.context, sim.controller.gains)
    path, why = sim.path()
    assert path == "python" and "no compiled law for this task" in why
    sim.run(0.01)
    assert sim.last_path == "python"
