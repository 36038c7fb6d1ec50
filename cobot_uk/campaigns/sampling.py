"""Uncertain plants drawn from a campaign's distributions, each a scenario of its own.

Plant ``i`` gets its own ``numpy.random.SeedSequence`` child of the campaign seed (``spawn``):
its parameters are drawn from one stream of it and its plant seed (the encoders' count
offsets, the disturbance's phase, the links' deviations) from another, so that plant ``i`` is
the same whatever the number of plants, the order of the runs or the machine, and every
controller meets exactly the same plant.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from cobot_uk.campaigns.spec import CampaignSpec
from cobot_uk.errors import InvalidParameterError
from cobot_uk.robots import RobotDescription
from cobot_uk.robots import urdf as urdf_tools
from cobot_uk.scenario.build import link_mass_scales, module_data
from cobot_uk.scenario.schema import Scenario
from cobot_uk.simulation.disturbance import Disturbance


@dataclass(frozen=True)
class PlantSample:
    """Plant ``index``: its drawn ``parameters`` (flat: one value per joint or link as
    ``name.joint``, and a ``name_mean`` over them) and the ``scenario`` that builds it."""

    index: int
    seed: int
    parameters: dict[str, float]
    scenario: Scenario


def _uniform(rng: np.random.Generator, bounds: tuple[float, float], size: int | None = None):
    low, high = bounds
    return rng.uniform(low, high, size) if high > low else np.full(size or (), low)


# a module's value drawn -> the distribution that scales it
SCALED_BY = {"f_c": "friction_scale", "f_s": "friction_scale", "f_v": "friction_scale",
             "R": "R_scale", "L": "L_scale", "k_t": "k_t_scale"}  # fmt: skip


def _check_finite(modules: dict[str, list], d: dict, joints) -> None:
    """Refuse a drawn module value that is not finite (a scale's high of 1e308 times the
    nominal value), naming the distribution that drew it."""
    for key, values in modules.items():
        bad = next((j for j, x in enumerate(values) if not np.isfinite(x)), None)
        if bad is not None:
            name = SCALED_BY[key]
            raise InvalidParameterError(
                f"distributions.{name}.high = {d[name].high:g} scales {key} of {joints[bad]} "
                f"to {values[bad]:g}, not a finite number; give a scale a module can have"
            )


def sample_plants(spec: CampaignSpec, base: Scenario, robot: RobotDescription,
                  samples: int | None = None) -> list[PlantSample]:  # fmt: skip
    """The first ``samples`` (default ``spec.samples``) plants of the campaign."""
    n = spec.samples if samples is None else samples
    children = np.random.SeedSequence(spec.seed).spawn(n)
    truth, _ = module_data(base, robot)
    joints = robot.joint_names
    links = urdf_tools.inertial_links(robot.urdf)
    d = spec.distributions
    _, high = d["payload_kg"].bounds(robot.rated_payload_kg, "payload_kg")
    if robot.rated_payload_kg is not None and high > robot.rated_payload_kg:
        raise InvalidParameterError(
            f"distributions.payload_kg.high = {high:g} kg is beyond the rated payload of "
            f"{robot.name!r}, {robot.rated_payload_kg:g} kg (set robot.rated_payload_kg in the "
            "campaign's scenario to study an overload)"
        )
    out = []
    for i, child in enumerate(children):
        draws, plant_seed = child.spawn(2)
        rng = np.random.default_rng(draws)
        seed = int(plant_seed.generate_state(1)[0])
        payload = float(_uniform(rng, d["payload_kg"].bounds(robot.rated_payload_kg, "payload_kg")))
        lo, hi = d["link_mass_scale"].bounds(None, "link_mass_scale")
        friction = _uniform(rng, d["friction_scale"].bounds(None, "friction_scale"), len(joints))
        r_scale = _uniform(rng, d["R_scale"].bounds(None, "R_scale"), len(joints))
        l_scale = _uniform(rng, d["L_scale"].bounds(None, "L_scale"), len(joints))
        k_scale = _uniform(rng, d["k_t_scale"].bounds(None, "k_t_scale"), len(joints))
        amp = float(_uniform(rng, d["disturbance_amplitude"].bounds(None, "")))
        freq = float(_uniform(rng, d["disturbance_frequency_hz"].bounds(None, "")))
        # the scenario's own truth scales are folded in, so that each is applied once and the
        # recorded factors are those of the plant against the nominal module
        friction = friction * base.plant.friction_scale
        k_scale = k_scale * base.plant.k_t_scale
        with np.errstate(over="ignore"):  # an overflow is refused below, naming its range
            modules = {
                "f_c": [m.friction.f_c * s for m, s in zip(truth, friction, strict=True)],
                "f_s": [m.friction.f_s * s for m, s in zip(truth, friction, strict=True)],
                "f_v": [m.friction.f_v * s for m, s in zip(truth, friction, strict=True)],
                "R": [m.motor.R * s for m, s in zip(truth, r_scale, strict=True)],
                "L": [m.motor.L * s for m, s in zip(truth, l_scale, strict=True)],
                "k_t": [m.motor.k_t * s for m, s in zip(truth, k_scale, strict=True)],
            }
        _check_finite(modules, d, joints)
        modules = {**base.plant.modules, **{k: tuple(map(float, v)) for k, v in modules.items()}}
        plant = replace(
            base.plant,
            payload_kg=payload,
            friction_scale=1.0,  # folded into the drawn module values above
            k_t_scale=1.0,
            mass_scale=0.5 * (lo + hi),  # each link x U(lo, hi), drawn from the plant seed
            mass_spread=(hi - lo) / (hi + lo),
            seed=seed,
            modules=modules,
            disturbance=Disturbance("sine", amp, freq, 0.0, "random") if amp > 0 else Disturbance(),
        )
        scenario = replace(base, name=f"{base.name}#plant{i}", plant=plant)
        mass = link_mass_scales(scenario, robot)
        params: dict[str, Any] = {"payload_kg": payload, "disturbance_amplitude": amp,
                                  "disturbance_frequency_hz": freq}  # fmt: skip
        per = (("friction_scale", friction, joints), ("R_scale", r_scale, joints),
               ("L_scale", l_scale, joints), ("k_t_scale", k_scale, joints),
               ("link_mass_scale", [mass[k] for k in links], links))  # fmt: skip
        for name, values, keys in per:
            values = np.asarray(values, dtype=float)
            params[f"{name}_mean"] = float(values.mean())
            params.update({f"{name}.{k}": float(x) for k, x in zip(keys, values, strict=True)})
        out.append(PlantSample(i, seed, params, scenario))
    return out
