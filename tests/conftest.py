"""Shared fixtures: the reference joint module, the single-joint bench, tiny inline arms; a
command run as a user runs it; Ctrl-C for the tests that send it."""

from __future__ import annotations

import signal

import numpy as np
import pytest

from cobot_uk.actuators import load_module, make_friction
from cobot_uk.constraints.base import Constraint, ConstraintTerms
from cobot_uk.dynamics import NominalModel
from cobot_uk.robots import load_robot


@pytest.fixture(scope="session")
def module():
    return load_module("tbm6025_csf17")


@pytest.fixture(scope="session")
def joint_robot():
    return load_robot("joint_module")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def sigint_default() -> None:
    """``preexec_fn`` of a process a test sends Ctrl-C (SIGINT) to: SIGINT at its default,
    so that the process's Python turns it into KeyboardInterrupt even where the suite itself
    runs with SIGINT ignored (a background job: ``pytest ... &``, ``nohup``), which a process
    would inherit. (The commands themselves keep what their launcher chose: a run started
    with SIGINT ignored is meant not to stop on the terminal's Ctrl-C.)"""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.fixture
def sigint_raises():
    """Ctrl-C (SIGINT) raises KeyboardInterrupt in this process during the test, as in a
    terminal, even where the suite runs with SIGINT ignored; put back after it."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def three_link_urdf() -> str:
    """A 3-DoF spatial arm (tiny inline model for edge cases of the general constraint path)."""
    links = []
    joints = []
    axes = ["0 0 1", "0 1 0", "0 1 0"]
    parent = "base"
    for i in range(3):
        name = f"l{i + 1}"
        links.append(
            f'<link name="{name}"><inertial><origin xyz="0.1 0 0.05" rpy="0 0 0"/>'
            f'<mass value="{1.0 + 0.3 * i}"/><inertia ixx="0.01" ixy="0.001" ixz="0" iyy="0.02" '
            f'iyz="0.002" izz="0.015"/></inertial></link>'
        )
        origin = "0 0 0.1" if i == 0 else "0.25 0 0"
        joints.append(
            f'<joint name="j{i + 1}" type="revolute"><parent link="{parent}"/>'
            f'<child link="{name}"/><origin xyz="{origin}" rpy="0 0 0"/><axis xyz="{axes[i]}"/>'
            f'<limit lower="-3" upper="3" effort="50" velocity="3"/></joint>'
        )
        parent = name
    return '<robot name="three_link"><link name="base"/>' + "".join(links + joints) + "</robot>"


class FixedConstraint(Constraint):
    """Constant A, b, c: the general (non-identity) path of the UK controller."""

    def __init__(self, A, b, c):
        self.A, self.b, self.c = (np.asarray(x, float) for x in (A, b, c))
        self.m, self.n = self.A.shape

    def evaluate(self, state, t):
        return ConstraintTerms(self.A, self.b, self.c)


@pytest.fixture(scope="session")
def arm():
    """The nominal model of the inline 3-link arm, reference-module friction on every joint."""
    mod = load_module("tbm6025_csf17")
    fr = make_friction("coulomb_viscous", [mod.friction] * 3)
    return NominalModel(three_link_urdf(), ("j1", "j2", "j3"), [0.3, 0.2, 0.1], [0.1] * 3, fr)


def run_cli(main, argv, folder, capsys):
    """A command's ``main(argv)`` as a user runs it: (exit status, its ``error:`` lines, all of
    stderr, the names it made under ``folder``); no traceback may reach stderr."""
    before = {p.name for p in folder.iterdir()}
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    return code, lines, err, {p.name for p in folder.iterdir()} - before


def kill_and_wait_for_children(proc, timeout_s: float = 5.0) -> tuple[list, list]:
    """SIGKILL ``proc`` (a campaign, a tune) and give its children ``timeout_s`` to end with
    it: (its children when it was killed, those still alive after). Needs psutil."""
    import psutil

    children = psutil.Process(proc.pid).children(recursive=True)
    proc.kill()
    proc.wait()
    _, alive = psutil.wait_procs(children, timeout=timeout_s)
    return children, alive
