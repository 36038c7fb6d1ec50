import numpy as np
import pytest

from cobot_uk.errors import InvalidParameterError
from cobot_uk.experiments import Job, run_campaign
from cobot_uk.scenario.defaults import default_scenario


def _jobs():
    sc = default_scenario("joint_module", "sine")
    return [Job(sc, c, duration_s=0.3) for c in ("pid", "uk-arc", "ctc")]


def test_process_engine_matches_serial_in_order():
    serial = run_campaign(_jobs(), engine="serial")
    parallel = run_campaign(_jobs(), engine="process", workers=2)
    assert [r.job.controller for r in parallel] == ["pid", "uk-arc", "ctc"]
    for a, b in zip(serial, parallel, strict=True):
        np.testing.assert_array_equal(a.result.q, b.result.q)


def test_progress_is_reported_per_job():
    seen = []
    run_campaign(_jobs(), engine="serial", progress=lambda d, t, r: seen.append((d, t)))
    assert seen == [(1, 3), (2, 3), (3, 3)]


def test_unknown_engine():
    with pytest.raises(InvalidParameterError, match="engine must be one of serial, process, ray"):
        run_campaign(_jobs(), engine="dask")


@pytest.mark.slow
@pytest.mark.xdist_group("ray")  # one local Ray cluster at a time under xdist
def test_ray_engine_matches_serial():
    """Ray started by the engine (when none runs) and left as it was found."""
    ray = pytest.importorskip(
        "ray", reason="Ray is the optional engine: pip install 'cobot_uk[distributed]'"
    )
    running = ray.is_initialized()
    serial = run_campaign(_jobs(), engine="serial")
    remote = run_campaign(_jobs(), engine="ray", workers=2)
    assert ray.is_initialized() == running
    assert [r.job.controller for r in remote] == ["pid", "uk-arc", "ctc"]
    for a, b in zip(serial, remote, strict=True):
        np.testing.assert_array_equal(a.result.q, b.result.q)
