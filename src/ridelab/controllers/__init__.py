"""Controllers: one contract the engine dispatches on, the paper's laws and baselines.

Kinds: :class:`LinearController` (continuous linear
output feedback on named sensors), :class:`SampledController` (a discrete law under
zero-order hold), :class:`ForceLoop` (ARC / backstepping tracking a virtual force from
either), and bare ``command`` laws (scipy path only).
"""

from ridelab.controllers._base import CAPABILITIES, Controller, SampledCapable, ValveDriven
from ridelab.controllers._capability import (
    CommandLaw,
    ForceLoopLaw,
    Law,
    LinearLaw,
    SampledLaw,
    controller_kind,
    fast_refusal,
    law_of,
)
from ridelab.controllers._laws import ARC, Backstepping, ForceLoop, ForceLoopCapable, LawMatrices
from ridelab.controllers._linear_law import Ideal, LinearController, LinearLawCapable, Passive
from ridelab.controllers._registry import (
    CONTROLLERS,
    ENTRY_POINT_GROUP,
    ControllerEntry,
    available_controllers,
    make_controller,
    needs_design,
    register_controller,
)
from ridelab.controllers._sampled import SampledController

__all__ = [
    "ARC",
    "CAPABILITIES",
    "CONTROLLERS",
    "ENTRY_POINT_GROUP",
    "MPC",
    "Backstepping",
    "CommandLaw",
    "Controller",
    "ControllerEntry",
    "ForceLoop",
    "ForceLoopCapable",
    "ForceLoopLaw",
    "Ideal",
    "Law",
    "LawMatrices",
    "LinearController",
    "LinearLaw",
    "LinearLawCapable",
    "MLPController",
    "Passive",
    "SampledCapable",
    "SampledController",
    "SampledLaw",
    "SampledLinear",
    "ValveDriven",
    "available_controllers",
    "controller_kind",
    "fast_refusal",
    "law_of",
    "load_mlp",
    "make_controller",
    "needs_design",
    "register_controller",
]


def __getattr__(name: str) -> object:
    # the MLP's law is a numba function: loaded when first asked for, so that importing
    # ridelab (and the CLI's --help) does not load numba
    if name in ("MLPController", "load_mlp"):
        from ridelab.controllers import _mlp

        return getattr(_mlp, name)
    if name == "SampledLinear":  # likewise (and lq-preview's gain law)
        from ridelab.controllers import _preview

        return _preview.SampledLinear
    if name == "MPC":  # OSQP, loaded when first asked for
        from ridelab.controllers import _mpc

        return _mpc.MPC
    raise AttributeError(f"module 'ridelab.controllers' has no attribute {name!r}")
