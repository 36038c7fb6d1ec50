"""A campaign as data: which arm, task and controllers, how many plants, and how each uncertain
parameter of the plant is distributed.

Every distribution is ``uniform`` between ``low`` and ``high``. ``payload_kg`` may give
``high = "rated"`` (the arm's rated payload: the maker's for the arms, 1 kg for the single
joint module; a URDF arm's scenario gives it as ``robot.rated_payload_kg``). The ``*_scale``
parameters multiply the nominal value, drawn for every joint (``friction_scale``,
``R_scale``, ``L_scale``, ``k_t_scale``) or for every link (``link_mass_scale``: each link's
mass and inertia), independently. The disturbance is a sine on every joint with a drawn
amplitude [N m], frequency [Hz] and phase.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cobot_uk import validation as v
from cobot_uk.errors import InvalidParameterError, ScenarioError

# parameter -> (what it acts on, per joint / per link / once, unit)
PARAMETERS: dict[str, tuple[str, str, str]] = {
    "payload_kg": ("plant.payload_kg", "once", "kg"),
    "link_mass_scale": ("each link's mass and inertia", "per link", "-"),
    "friction_scale": ("plant.modules f_c, f_s, f_v", "per joint", "-"),
    "R_scale": ("plant.modules R", "per joint", "-"),
    "L_scale": ("plant.modules L", "per joint", "-"),
    "k_t_scale": ("plant.modules k_t", "per joint", "-"),
    "disturbance_amplitude": (
        "plant.disturbance amplitude (a sine on every joint)",
        "once",
        "N m",
    ),
    "disturbance_frequency_hz": ("plant.disturbance frequency", "once", "Hz"),
}
# the ranges: payload 0 to rated, links +-20 %, friction +-50 %, motor +-10 %
DEFAULTS: dict[str, tuple[float | str, float | str]] = {
    "payload_kg": (0.0, "rated"),
    "link_mass_scale": (0.8, 1.2),
    "friction_scale": (0.5, 1.5),
    "R_scale": (0.9, 1.1),
    "L_scale": (0.9, 1.1),
    "k_t_scale": (0.9, 1.1),
    "disturbance_amplitude": (0.0, 1.0),
    "disturbance_frequency_hz": (0.2, 2.0),
}


@dataclass(frozen=True)
class Distribution:
    """``uniform(low, high)``; ``high = "rated"`` for the payload (the arm's rating)."""

    low: float
    high: float | str

    def bounds(self, rated: float | None, name: str) -> tuple[float, float]:
        high = self.high
        if high == "rated":
            if rated is None:
                raise InvalidParameterError(
                    f"distributions.{name}: high = 'rated', but the arm has no rated payload; "
                    "give a number, or robot.rated_payload_kg in the campaign's scenario"
                )
            high = rated
        return float(self.low), float(high)


def _distribution(name: str, data: Any, where: str) -> Distribution:
    key = f"{where}distributions.{name}"
    if name not in PARAMETERS:
        raise ScenarioError(f"unknown key {name!r} in {key.rsplit('.', 1)[0]}; allowed: "
                            f"{', '.join(PARAMETERS)}")  # fmt: skip
    if isinstance(data, dict):
        v.check_keys(key, data, ["low", "high"])
        low, high = data.get("low"), data.get("high")
    elif isinstance(data, (list, tuple)) and len(data) == 2:
        low, high = data
    else:
        raise ScenarioError(f"{key} must be [low, high] or {{ low = ..., high = ... }}, got "
                            f"{data!r}")  # fmt: skip
    low = v.real(f"{key}.low", low)
    if high != "rated":
        high = v.real(f"{key}.high", high)
        if high < low:
            raise InvalidParameterError(f"{key}: high {high:g} is below low {low:g}")
    elif name != "payload_kg":
        raise InvalidParameterError(f"{key}.high = 'rated' is for payload_kg only")
    if name.endswith("_scale") and low <= 0:
        raise InvalidParameterError(f"{key}.low must be > 0 (a scale factor), got {low:g}")
    if name in ("payload_kg", "disturbance_amplitude") and low < 0:
        raise InvalidParameterError(f"{key}.low must be >= 0, got {low:g}")
    if name == "disturbance_frequency_hz" and low <= 0:
        raise InvalidParameterError(f"{key}.low must be > 0 Hz, got {low:g}")
    return Distribution(low, high)


def default_failure_metric(task: str) -> str:
    """The metric a campaign of ``task`` is judged on where it names none: the steady error
    for a step or point-to-point task (whose max error is the step itself), else the max
    error."""
    return "steady_error" if task in ("step", "p2p") else "max_error"


@dataclass(frozen=True)
class CampaignSpec:
    """What a campaign runs; see the module docstring for the distributions."""

    robot: str = "panda"
    task: str = "sine"
    controllers: tuple[str, ...] = ("uk-arc", "uk-arc-bl", "pid", "smc", "asmc", "ctc")
    samples: int = 20
    seed: int = 0
    scenario: str | None = None  # a scenario file in place of scenarios/<robot>_<task>.toml
    duration_s: float | None = None  # default: the scenario's
    # a run whose max error exceeds this (deg for joint tasks, mm for end-effector tasks)
    # counts as failed, as does a diverged one
    error_bound: float = 5.0
    # the metric the bound applies to: default max_error, steady_error for step / p2p tasks
    # (whose max error is the step itself) and for a task that starts away from its reference
    # (an initial offset: the max error is the offset)
    failure_metric: str | None = None
    distributions: dict[str, Distribution] = field(
        default_factory=lambda: {k: Distribution(*b) for k, b in DEFAULTS.items()}
    )

    @property
    def judged_on(self) -> str:
        """The metric a run's failure is judged on (see ``failure_metric``)."""
        if self.failure_metric is not None:
            return self.failure_metric
        return default_failure_metric(self.task)

    def __post_init__(self) -> None:
        if not isinstance(self.robot, str) or not isinstance(self.task, str):
            raise InvalidParameterError("campaign.robot and campaign.task must be names")
        if (
            isinstance(self.controllers, str)
            or not self.controllers
            or not all(isinstance(c, str) and c for c in self.controllers)
        ):
            raise InvalidParameterError(
                f"campaign.controllers must be a list of controller names, got {self.controllers!r}"
            )
        repeated = sorted({c for c in self.controllers if self.controllers.count(c) > 1})
        if repeated:
            raise InvalidParameterError(f"campaign.controllers names {repeated} twice")
        v.positive_int("campaign.samples", self.samples)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InvalidParameterError(f"campaign.seed must be an integer >= 0, got {self.seed!r}")
        if self.duration_s is not None:
            v.positive("campaign.duration_s", self.duration_s)
        v.positive("campaign.error_bound", self.error_bound)
        if self.failure_metric not in (None, "max_error", "steady_error", "rms_error"):
            raise InvalidParameterError(
                "campaign.failure_metric must be max_error, steady_error or rms_error, got "
                f"{self.failure_metric!r}"
            )
        if not math.isfinite(self.error_bound):
            raise InvalidParameterError("campaign.error_bound must be finite")


def campaign_from_mapping(data: dict[str, Any], where: str = "") -> CampaignSpec:
    """A :class:`CampaignSpec` from ``{"campaign": {...}, "distributions": {...}}``."""
    prefix = f"{where}: " if where else ""
    try:
        v.check_keys(where or "campaign file", data, ["campaign", "distributions"])
        top = data.get("campaign", {})
        if not isinstance(top, dict):
            raise ScenarioError("[campaign] must be a table")
        dists = dict(DEFAULTS)
        given = data.get("distributions", {})
        if not isinstance(given, dict):
            raise ScenarioError("[distributions] must be a table")
        out = {k: Distribution(*b) for k, b in dists.items()}
        for name, value in given.items():
            out[name] = _distribution(name, value, "")
        kwargs = dict(top)
        if "controllers" in kwargs and isinstance(kwargs["controllers"], list):
            kwargs["controllers"] = tuple(kwargs["controllers"])
        v.check_keys("[campaign]", kwargs, ["robot", "task", "controllers", "samples", "seed",
                                            "scenario", "duration_s", "error_bound",
                                            "failure_metric"])  # fmt: skip
        return CampaignSpec(**kwargs, distributions=out)
    except (ScenarioError, InvalidParameterError) as exc:
        raise ScenarioError(f"{prefix}{exc}") from exc


def load_campaign(path: str | Path) -> CampaignSpec:
    """Read a campaign TOML file (``[campaign]`` and ``[distributions]``)."""
    path = Path(path)
    data = v.read_toml(path, "campaign")
    if "campaign" not in data:  # a file of [distributions] only ran the default campaign
        raise ScenarioError(
            f"{path}: a campaign file needs the table [campaign] (robot, task, controllers, "
            "samples, ...; defaults are not guessed for a file)"
        )
    spec = campaign_from_mapping(data, where=str(path))
    if spec.scenario is not None and not Path(spec.scenario).is_absolute():
        from dataclasses import replace

        spec = replace(spec, scenario=str(path.resolve().parent / spec.scenario))
    return spec


def spec_doc(spec: CampaignSpec) -> dict[str, Any]:
    """``spec`` as a campaign folder's ``campaign.json`` holds it (JSON types)."""
    import json
    from dataclasses import asdict

    doc = asdict(spec)
    doc["distributions"] = {k: asdict(d) for k, d in spec.distributions.items()}
    return json.loads(json.dumps(doc))  # as it reads back from campaign.json


# what a campaign folder may grow in: more plants, more controllers (its runs are kept)
GROWS = ("samples", "controllers")


def differences(stored: dict[str, Any], spec: CampaignSpec) -> list[str]:
    """What makes ``spec`` another campaign than the folder's (``stored``, its campaign.json):
    each field that differs, but for those it may grow in (:data:`GROWS`), with both values."""
    doc = spec_doc(spec)
    out = []
    for key in doc:
        if key in GROWS or stored.get(key) == doc[key]:
            continue
        if key == "distributions" and isinstance(stored.get(key), dict):
            names = sorted(n for n in {*doc[key], *stored[key]}
                           if doc[key].get(n) != stored[key].get(n))  # fmt: skip
            out += [f"distributions.{n} ({stored[key].get(n)} there, {doc[key].get(n)} asked)"
                    for n in names]  # fmt: skip
        else:
            there, asked = (_shown(key, x, d) for x, d in ((stored.get(key), stored),
                                                           (doc[key], doc)))  # fmt: skip
            out.append(f"{key} ({there} there, {asked} asked)")
    return out


def _shown(key: str, value: Any, doc: dict[str, Any]) -> str:
    """A field of a campaign (``doc``, as campaign.json holds it) as a refusal names it: what
    an unset one stands for (the scenario's duration, the robot's own scenario, the task's
    default metric)."""
    if value is not None:
        return repr(value)
    if key == "scenario":
        return "the robot's own"
    if key == "failure_metric":
        return f"{default_failure_metric(doc.get('task'))} by default"
    return "the scenario's"  # duration_s: the scenario's own


def grown(stored: dict[str, Any], spec: CampaignSpec) -> tuple[CampaignSpec, list[str]]:
    """``spec`` grown to all that the folder's campaign (``stored``, the same campaign by
    :func:`differences`) holds: its plants where it holds more than asked, its controllers
    and then the new ones. The tables and the summary cover the whole folder, never a subset
    of it; the notes say where that is more than was asked."""
    from dataclasses import replace

    notes = []
    samples = stored.get("samples")
    if isinstance(samples, int) and samples > spec.samples:
        notes.append(f"the folder holds {samples} plants, more than the {spec.samples} asked: "
                     f"all {samples} are reported (choose another folder for a campaign of "
                     f"{spec.samples})")  # fmt: skip
        spec = replace(spec, samples=samples)
    there = [c for c in stored.get("controllers") or [] if isinstance(c, str)]
    added = [c for c in spec.controllers if c not in there]
    missing = [c for c in there if c not in spec.controllers]
    if there and added:
        notes.append(f"extending the campaign with {', '.join(added)}: the finished runs of "
                     f"{', '.join(there)} are kept")  # fmt: skip
    if missing:
        notes.append(f"the folder also holds {', '.join(missing)}: reported with the others")
    if there:
        spec = replace(spec, controllers=(*there, *added))
    return spec, notes
