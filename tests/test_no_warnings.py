"""No library warning reaches the terminal of the main job (meshcat's zmq, matplotlib, Ray's INFO
line are each silenced or fixed at their source), while the project's own warnings stay
visible."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _python(args, cwd, **kw):
    """``python -W default ARGS``: every warning shown once, DeprecationWarnings of the
    libraries too (stricter than a plain run, which hides those), the worktree imported."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONWARNINGS"}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return subprocess.run([sys.executable, "-W", "default", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300, **kw)  # fmt: skip


def test_the_main_job_prints_no_warning(tmp_path):
    """``run_arm.py --task sine`` in its short form, plots and animation included."""
    proc = _python([str(ROOT / "scripts" / "run_arm.py"), "--task", "sine", "--duration", "0.2",
                    "--out", str(tmp_path / "out")], cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "Warning" not in proc.stderr, proc.stderr
    assert (tmp_path / "out" / "animation.html").is_file()  # the meshcat path ran


def test_the_projects_own_warnings_stay_visible(tmp_path):
    """After every module that silences a library's warning is imported, a warning of the
    project's own (and any other library's) still reaches stderr: no blanket filter."""
    code = (
        "import warnings\n"
        "import cobot_uk.viewer, cobot_uk.viewer.live, cobot_uk.analysis.plots\n"
        "import cobot_uk.experiments.campaign, cobot_uk.cli.run_arm\n"
        "from cobot_uk.errors import SingularityWarning\n"
        "warnings.warn('the rows lose rank', SingularityWarning)\n"
        "warnings.warn('a deprecated call', DeprecationWarning)\n"
        "assert not [f for f in warnings.filters if f[0] == 'ignore' and f[1] is None\n"
        "            and f[2] in (Warning, UserWarning)], warnings.filters\n"
    )
    proc = _python(["-c", code], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "SingularityWarning: the rows lose rank" in proc.stderr
    assert "DeprecationWarning: a deprecated call" in proc.stderr


def test_ray_is_started_without_its_info_line(monkeypatch):
    """Ray logs "INFO worker.py -- Started a local Ray instance." to the terminal unless its
    logger is set to WARNING when the campaign starts it."""
    ray = pytest.importorskip("ray", reason="Ray is the optional engine")
    from cobot_uk.experiments import campaign

    seen = []

    class _StopError(Exception):
        pass

    def init(**kwargs):
        seen.append(kwargs)
        raise _StopError

    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    monkeypatch.setattr(ray, "init", init)
    monkeypatch.setattr(ray, "shutdown", lambda: None)
    for address in (None, "ray://cluster:10001"):
        with pytest.raises(_StopError):
            campaign._run_ray([], 1, lambda i, r: None, address=address)
    assert [kw["logging_level"] for kw in seen] == ["WARNING", "WARNING"]
    assert all(kw["log_to_driver"] is False for kw in seen)
