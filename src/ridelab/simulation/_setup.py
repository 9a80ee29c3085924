"""Resolving what a closed loop is made of: design model, plant, controller, actuator.

Shared by :func:`~ridelab.simulation.simulate` and the frequency analysis, so both accept
the same arguments and refuse the same mismatches with the same messages.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ridelab.actuators import ElectroHydraulic, build_actuator
from ridelab.config import Config, apply_overrides, load_config
from ridelab.controllers import Controller, law_of, make_controller
from ridelab.errors import InvariantError, SimulationError
from ridelab.vehicles import Vehicle, build_vehicle

__all__ = ["LoopSetup", "design_identity", "setup_loop"]


@dataclass(frozen=True, eq=False)
class LoopSetup:
    """The parts of one closed loop.

    Attributes
    ----------
    design_config : what the controller is designed for and believes.
    plant_config : the simulated car and actuator.
    controller : built on the design model.
    vehicle : the plant's vehicle.
    hydraulics : the plant's electrohydraulic actuator when the controller drives valves,
        else None (passive and ideal loops have no actuator dynamics).
    design_facts : for the run's facts (``SimResult.info["design"]``), when a design was
        passed: ``{"key": its key, "checked": True}`` for a ridelab Design (checked to be
        the design model's), ``{"key": None, "checked": False}`` for any other object with
        ``H`` and ``P``; None when no design was passed (the controller makes its own).
    """

    design_config: Config
    plant_config: Config
    controller: Controller
    vehicle: Vehicle
    hydraulics: ElectroHydraulic | None
    design_facts: dict[str, Any] | None = None


def resolve_configs(
    config: Config | str | Path, plant: Config | Mapping[str, Any] | None
) -> tuple[Config, Config]:
    """(design model, plant): ``config`` loaded if a name or path; ``plant`` a Config, dotted
    overrides of the design model, or None for the same car."""
    design_cfg = config if isinstance(config, Config) else load_config(config)
    if plant is None:
        return design_cfg, design_cfg
    if isinstance(plant, Config):
        return design_cfg, plant
    return design_cfg, apply_overrides(design_cfg, plant)


def setup_loop(
    config: Config | str | Path,
    controller: str | Controller,
    *,
    plant: Config | Mapping[str, Any] | None = None,
    design: Any = None,
    use_cache: bool = True,
) -> LoopSetup:
    """Resolve ``config`` (design model) and ``plant`` (a Config, or dotted overrides of the
    design model, or None for the same car), build the controller and check they fit.

    A ``design`` that is a ridelab Design must have been solved for the design model: the
    request the design model makes with the design's own options must have the design's
    key, else a DesignError names what differs (a design is run on another car with
    ``config=`` its model and ``plant=`` that car)."""
    design_cfg, plant_cfg = resolve_configs(config, plant)
    facts = design_identity(design, design_cfg)
    ctrl = (
        controller
        if isinstance(controller, Controller)
        else make_controller(controller, design_cfg, design=design, use_cache=use_cache)
    )
    car = build_vehicle(plant_cfg)
    if ctrl.n_corners != car.n_corners:
        raise SimulationError(
            f"the controller is for {ctrl.n_corners} corners, the plant has {car.n_corners}"
        )
    actuator = build_actuator(plant_cfg)
    hydraulic = law_of(ctrl).hydraulic
    if hydraulic and actuator.is_ideal:
        raise SimulationError(
            f"controller {ctrl.name!r} drives hydraulic valves; the plant's actuator.kind is "
            "'ideal'. Use controller 'ideal' for an ideal force actuator."
        )
    hyd: ElectroHydraulic | None = None
    if hydraulic:
        if not isinstance(actuator, ElectroHydraulic):
            raise InvariantError("an ideal one was refused above")
        hyd = actuator
    return LoopSetup(design_cfg, plant_cfg, ctrl, car, hyd, facts)


def design_identity(design: Any, design_cfg: Config) -> dict[str, Any] | None:
    """The run facts of a passed ``design`` (see :attr:`LoopSetup.design_facts`), after
    checking that a ridelab Design was solved for ``design_cfg``'s model
    (:func:`ridelab.synthesis.check_design_model`, which raises a DesignError if not)."""
    if design is None:
        return None
    from ridelab.synthesis import check_design_model

    return check_design_model(design, design_cfg)
