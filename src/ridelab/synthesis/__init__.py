"""H-infinity synthesis by LMIs: the virtual-force state feedback and a general dynamic
output feedback (:func:`hinf_output_feedback`, by Riccati or LMIs) on generalised plants, which
:func:`weighted_plant` builds from a car's named signals and weighting filters.

The virtual-force synthesis (spec Sec. 2, paper Lemma 1), certified.

:func:`design_hinf` solves the linearised LMIs (5)-(6) with the actuator-force constraint that
makes them well posed, in scaled coordinates, and checks the result by methods that do not use
the LMI (:class:`~ridelab.synthesis.Certificate`). The choices of a design are one
:class:`DesignOptions`; the result, a :class:`Design`, is its request (:class:`DesignRequest`),
its :class:`Solution` and its certificate. :func:`load_or_design` does the same through a disk
cache (:class:`DesignCache`). cvxpy and scipy are imported only when a design is solved.
"""

from ridelab.synthesis._api import check_design_model, design_hinf, load_or_design
from ridelab.synthesis._cache import DesignCache, default_cache_dir
from ridelab.synthesis._certify import Certificate, frequency_sweep_peak, hinf_norm
from ridelab.synthesis._design import JSON_CONTRACT_KEYS, Design, Solution
from ridelab.synthesis._of_loop import closed_loop as output_feedback_closed_loop
from ridelab.synthesis._of_norm import hinf_norm_proper
from ridelab.synthesis._of_plant import GeneralisedPlant
from ridelab.synthesis._output_feedback import OutputFeedbackDesign, hinf_output_feedback
from ridelab.synthesis._projection import project_to_half_car, unfold_half_car
from ridelab.synthesis._request import FROM_CONFIG, DesignOptions, DesignRequest
from ridelab.synthesis._scaling import Scaling
from ridelab.synthesis._weighted import Weight, WeightedPlant, weighted_plant

__all__ = [
    "FROM_CONFIG",
    "JSON_CONTRACT_KEYS",
    "Certificate",
    "Design",
    "DesignCache",
    "DesignOptions",
    "DesignRequest",
    "GeneralisedPlant",
    "OutputFeedbackDesign",
    "Scaling",
    "Solution",
    "Weight",
    "WeightedPlant",
    "check_design_model",
    "default_cache_dir",
    "design_hinf",
    "frequency_sweep_peak",
    "hinf_norm",
    "hinf_norm_proper",
    "hinf_output_feedback",
    "load_or_design",
    "output_feedback_closed_loop",
    "project_to_half_car",
    "unfold_half_car",
    "weighted_plant",
]
