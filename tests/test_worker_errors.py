"""Errors raised in worker processes reach the caller as themselves, not as a broken pool."""

import inspect
import pickle
import time

import psutil
import pytest

from cobot_uk import errors
from cobot_uk.errors import CobotUKError, UnknownNameError, WorkerError
from cobot_uk.experiments import Job, run_campaign
from cobot_uk.experiments.campaign import _run_job_in_worker
from cobot_uk.scenario.defaults import default_scenario

SAMPLE_ARGS = {
    "kind": "controller",
    "name": "nosuch",
    "available": ["pid", "ctc"],
    "message": "something went wrong",
    "result": {"logged": [1.0, 2.0]},
    "zmq_url": "tcp://127.0.0.1:6000",
}


def error_classes():
    return [
        cls
        for _, cls in inspect.getmembers(errors, inspect.isclass)
        if issubclass(cls, CobotUKError) and cls.__module__ == errors.__name__
    ]


def build(cls):
    """An instance of ``cls`` made from its own signature, a sample value for each argument."""
    args = []
    for p in list(inspect.signature(cls.__init__).parameters.values())[1:]:
        if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            if p.kind is p.VAR_POSITIONAL:
                args.append("a message")
            continue
        args.append(SAMPLE_ARGS.get(p.name, f"sample {p.name}"))
    return cls(*args)


def state(exc):
    return {k: v for k, v in vars(exc).items() if not k.startswith("_")}


def test_every_error_class_is_covered():
    names = {cls.__name__ for cls in error_classes()}
    assert {"CobotUKError", "UnknownNameError", "SimulationDivergedError"} <= names


@pytest.mark.parametrize("cls", error_classes(), ids=lambda c: c.__name__)
def test_every_error_pickles_as_itself(cls):
    exc = build(cls)
    exc.add_note("a note")
    back = pickle.loads(pickle.dumps(exc))
    assert type(back) is cls
    assert str(back) == str(exc)
    assert back.args == exc.args
    assert state(back) == state(exc)
    assert back.__notes__ == ["a note"]


def test_keyword_arguments_and_later_attributes_survive():
    exc = errors.SimulationDivergedError("diverged at t=1 s", result=[1, 2])
    exc.step = 7
    back = pickle.loads(pickle.dumps(exc))
    assert (str(back), back.result, back.step) == ("diverged at t=1 s", [1, 2], 7)


def test_an_error_of_ones_own_pickles_too():
    back = pickle.loads(pickle.dumps(_OwnError(3, "x")))
    assert type(back) is _OwnError and (back.a, back.b, str(back)) == (3, "x", "own 3 x")


class _OwnError(UnknownNameError):
    def __init__(self, a, b):
        self.a, self.b = a, b
        CobotUKError.__init__(self, f"own {a} {b}")


class _UnpicklableError(Exception):
    def __init__(self, a, b):  # Exception pickles only (message,): unpickling fails
        super().__init__(f"{a}/{b}")


def _bad_job(job):
    raise _UnpicklableError(1, 2)


def test_an_exception_that_does_not_pickle_comes_back_as_a_worker_error(monkeypatch):
    from cobot_uk.experiments import campaign

    monkeypatch.setattr(campaign, "run_job", _bad_job)
    with pytest.raises(WorkerError, match=r"_UnpicklableError: 1/2") as err:
        _run_job_in_worker(None)
    assert "_bad_job" in err.value.remote_traceback
    pickle.loads(pickle.dumps(err.value))


def _jobs():
    sc = default_scenario("joint_module", "sine")
    return [
        Job(sc, "pid", duration_s=0.2),
        Job(sc, "nosuch", duration_s=0.2),
        Job(sc, "ctc", duration_s=0.2),
    ]


def _assert_unknown_controller(excinfo):
    exc = excinfo.value
    assert type(exc) is UnknownNameError
    assert (exc.kind, exc.name) == ("controller", "nosuch")
    assert "pid" in exc.available
    assert any("scenario 'joint_module_sine'" in n and "'nosuch'" in n for n in exc.__notes__)


def test_serial_engine_names_the_job():
    with pytest.raises(UnknownNameError, match="unknown controller 'nosuch'") as err:
        run_campaign(_jobs(), engine="serial")
    _assert_unknown_controller(err)


def test_process_engine_raises_the_workers_own_error_quickly():
    start = time.monotonic()
    with pytest.raises(UnknownNameError, match="unknown controller 'nosuch'; available:") as err:
        run_campaign(_jobs(), engine="process", workers=2)
    assert time.monotonic() - start < 60.0
    _assert_unknown_controller(err)


def _workers(wait_s: float = 5.0) -> set[int]:
    """This process's live children but multiprocessing's resource tracker (it stays, by
    design); a child that has exited but is not yet reaped (a zombie) is given ``wait_s``."""
    deadline = time.monotonic() + wait_s
    while True:
        live, zombies = set(), False
        for p in psutil.Process().children(recursive=True):
            try:
                if p.status() == psutil.STATUS_ZOMBIE:
                    zombies = True
                    continue
                if "resource_tracker" not in " ".join(p.cmdline()):
                    live.add(p.pid)
            except (psutil.NoSuchProcess, psutil.ZombieProcess):
                zombies = True
        if not zombies or time.monotonic() > deadline:
            return live
        time.sleep(0.05)


def test_process_engine_stops_the_other_jobs():
    sc = default_scenario("joint_module", "sine")
    failing = Job(sc, "nosuch", duration_s=0.2)
    jobs = [failing] + [Job(sc, "pid", duration_s=600.0)] * 3
    before = _workers()
    # the same pool of two with nothing else to do: its start, the failure and the stop, timed
    # on this machine as it is now (the suite's other workers, other users' load)
    start = time.monotonic()
    with pytest.raises(UnknownNameError):
        run_campaign([failing] * 2, engine="process", workers=2)
    alone = time.monotonic() - start
    start = time.monotonic()
    with pytest.raises(UnknownNameError):
        run_campaign(jobs, engine="process", workers=2)
    # the runs of about a minute each were not awaited: at most 20 s more than the pool alone
    assert time.monotonic() - start < alone + 20.0
    assert _workers() - before == set()


@pytest.mark.slow
@pytest.mark.xdist_group("ray")  # one local Ray cluster at a time under xdist
def test_ray_engine_raises_the_workers_own_error():
    pytest.importorskip("ray", reason="Ray is the optional engine")
    start = time.monotonic()
    with pytest.raises(UnknownNameError, match="unknown controller 'nosuch'; available:") as err:
        run_campaign(_jobs(), engine="ray", workers=2)
    assert time.monotonic() - start < 120.0
    _assert_unknown_controller(err)
