"""The one result type of a run, with the CSV column contract."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from ridelab.config import Config
from ridelab.errors import ConfigError, InvariantError
from ridelab.vehicles import Vehicle
from ridelab.vehicles._model import AXES

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["AXES", "AXIS_COLUMNS", "CSV_COLUMNS", "SimResult", "csv_columns"]

CSV_COLUMNS = (
    "t",
    "z",
    "theta",
    "phi",
    *(f"y{i}" for i in range(1, 5)),
    *(f"s{i}" for i in range(1, 5)),
    "z_dot",
    "theta_dot",
    "phi_dot",
    "z_acc",
    "theta_acc",
    "phi_acc",
    *(f"road{i}" for i in range(1, 5)),
    *(f"f{i}" for i in range(1, 5)),
    *(f"fa{i}" for i in range(1, 5)),
    *(f"u{i}" for i in range(1, 5)),
    "theta_hat",
)
"""Columns of ``timeseries.csv`` (contract). Columns that do not apply to a run are 0."""

AXIS_COLUMNS = ("theta", "phi", "theta_dot", "phi_dot", "theta_acc", "phi_acc")
"""The columns whose sign depends on the axes: the body angles, their rates and
accelerations. Outside ridelab's axes they are named ``<name>_<axes>``
(``theta_iso8855``, ...) so that a file says which convention it holds."""

_AXES_WORDS = {
    "ridelab": {"theta": "pitch, positive nose up", "phi": "roll, positive left side down"},
    "iso8855": {"theta": "pitch, positive nose down", "phi": "roll, positive right side down"},
}


def csv_columns(axes: str = "ridelab") -> tuple[str, ...]:
    """The contract columns in the sign convention ``axes`` (``"ridelab"``, ``"iso8855"``):
    ``CSV_COLUMNS`` for ridelab's, else the angle columns renamed ``<name>_<axes>``."""
    _check_axes(axes)
    if axes == "ridelab":
        return CSV_COLUMNS
    return tuple(f"{c}_{axes}" if c in AXIS_COLUMNS else c for c in CSV_COLUMNS)


def _check_axes(axes: Any) -> None:
    if axes not in AXES:
        raise ConfigError(f"axes must be one of {', '.join(AXES)}, got {axes!r}")


@dataclass(frozen=True, eq=False)
class SimResult:
    """Time histories of one simulation on the output grid, plus what produced them.

    All arrays share the first axis ``t`` (s, shape ``(N,)``). SI units throughout.

    Attributes
    ----------
    t : (N,) times (s).
    x : (N, 2n) plant state ``[q; q_dot]`` (m, rad, m/s, rad/s), labels ``vehicle.state_labels``.
    x_dot : (N, 2n) state derivative; its lower half holds the accelerations.
    road : (N, m) road displacement under each wheel (m).
    f : (N, m) actuator force (N), 0 for the passive car.
    fa : (N, m) H-infinity virtual force ``H x`` (N), 0 where no design is used.
    u : (N, m) valve opening (m), 0 where no valve is commanded.
    theta_hat : (N,) estimate of theta1 (N/m^5), 0 where nothing is estimated.
    vehicle : the simulated (plant) vehicle.
    config : the plant configuration.
    controller : controller name.
    info : run facts: method, dt, n_steps, wall_s, compile_s, flow_saturated, n_saturated ...
        (``axes`` after :meth:`in_axes`).
    extra : (N,) columns the controller declared (``LinearController(extra_outputs=...)``,
        ``SampledController.state_names``), written after the contract columns.

    Examples
    --------
    >>> import ridelab
    >>> res = ridelab.simulate("sun2013-quarter", "arc", "bump", t_end=0.5,
    ...                        road_options={"start": 0.1})
    >>> res.t.shape, res.x.shape, res.f.shape         # 1 ms grid; [zc, y1, zc', y1']; N
    ((501,), (501, 4), (501, 1))
    >>> res.controller, res.info["method"], float(res.theta_hat[0])    # theta_hat(0), N/m^5
    ('arc', 'fast', 1675000000000.0)
    >>> list(res.columns)[:4], res.metrics["sim"]["valid"]
    (['t', 'z', 'theta', 'phi'], True)
    """

    t: np.ndarray
    x: np.ndarray
    x_dot: np.ndarray
    road: np.ndarray
    f: np.ndarray
    fa: np.ndarray
    u: np.ndarray
    theta_hat: np.ndarray
    vehicle: Vehicle
    config: Config
    controller: str
    info: dict[str, Any] = field(default_factory=dict)
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    # -- axes ----------------------------------------------------------------------
    @property
    def axes(self) -> str:
        """Sign convention of theta, phi and their rates in ``x``, ``x_dot`` and the columns
        (``"ridelab"`` or ``"iso8855"``); the vehicle's: ``ridelab`` unless made by
        :meth:`in_axes`."""
        return self.vehicle.axes

    def in_axes(self, axes: str) -> SimResult:
        """The same run with its body angles in the sign convention ``axes`` (``"iso8855"``
        or ``"ridelab"``).

        ``"iso8855"``: theta (pitch) and phi (roll), their rates and accelerations change sign
        in ``x`` and ``x_dot`` (positive pitch nose down, positive roll right side down); the
        vehicle is the same car in those axes (``vehicle.axes``), so deflections and tyre
        deflections are unchanged; ``columns`` name the angle columns ``theta_iso8855`` etc.;
        ``info["axes"]`` records the convention. ``metrics`` are magnitudes, the same in both
        conventions, plus an ``"axes"`` key. ``in_axes("ridelab")`` converts back exactly.

        Examples
        --------
        >>> import ridelab
        >>> r = ridelab.simulate("sun2013-quarter", "passive", "bump", t_end=0.01)
        >>> r.in_axes("iso8855").axes, "z" in r.in_axes("iso8855").columns
        ('iso8855', True)
        """
        _check_axes(axes)
        if axes == self.axes:
            return self
        car = self.vehicle.in_axes(axes)
        # ridelab -> iso8855 and back are the same flip
        flip = np.ones(car.n_dof)
        flip[: car.n_body] = car.axis_signs * self.vehicle.axis_signs
        flip2 = np.concatenate([flip, flip])
        return dataclasses.replace(
            self,
            x=self.x * flip2,
            x_dot=self.x_dot * flip2,
            vehicle=car,
            info={**self.info, "axes": axes},
        )

    # -- views ---------------------------------------------------------------------
    @property
    def q(self) -> np.ndarray:
        """Generalised coordinates (N, n)."""
        return self.x[:, : self.vehicle.n_dof]

    @property
    def q_dot(self) -> np.ndarray:
        return self.x[:, self.vehicle.n_dof :]

    @property
    def q_acc(self) -> np.ndarray:
        return self.x_dot[:, self.vehicle.n_dof :]

    @property
    def body(self) -> np.ndarray:
        """Body coordinates ``[z, theta, phi][:n_body]`` (N, n_body)."""
        return self.x[:, : self.vehicle.n_body]

    @property
    def body_acc(self) -> np.ndarray:
        return self.q_acc[:, : self.vehicle.n_body]

    @property
    def deflection(self) -> np.ndarray:
        """Suspension spaces ``T q`` (N, m) (m)."""
        return self.q @ self.vehicle.T.T

    @property
    def deflection_rate(self) -> np.ndarray:
        return self.q_dot @ self.vehicle.T.T

    @property
    def tyre_deflection(self) -> np.ndarray:
        """``y_i - yo_i`` (N, m) (m); the dynamic tyre load is ``k_t`` times this."""
        return self.q[:, self.vehicle.n_body :] - self.road

    @property
    def e1(self) -> np.ndarray:
        """Force tracking error ``f - fa`` (N, m) (N)."""
        return self.f - self.fa

    # -- contract outputs -------------------------------------------------------------
    @cached_property
    def columns(self) -> dict[str, np.ndarray]:
        """The CSV columns of the contract, in order; absent ones are zeros. Outside ridelab's
        axes the angle columns are named ``<name>_<axes>`` (``theta_iso8855``, ...)."""
        n = len(self.t)
        zero = np.zeros(n)
        car = self.vehicle
        cols: dict[str, np.ndarray] = {"t": self.t}
        body = dict(zip(car.body_labels, range(car.n_body), strict=True))
        for name in ("z", "theta", "phi"):
            cols[name] = self.x[:, body[name]] if name in body else zero
        for i in range(4):
            cols[f"y{i + 1}"] = self.q[:, car.n_body + i] if i < car.n_corners else zero
        defl = self.deflection
        for i in range(4):
            cols[f"s{i + 1}"] = defl[:, i] if i < car.n_corners else zero
        for suffix, arr in (("_dot", self.q_dot), ("_acc", self.q_acc)):
            for name in ("z", "theta", "phi"):
                cols[name + suffix] = arr[:, body[name]] if name in body else zero
        for prefix, arr in (("road", self.road), ("f", self.f), ("fa", self.fa), ("u", self.u)):
            for i in range(4):
                cols[f"{prefix}{i + 1}"] = arr[:, i] if i < car.n_corners else zero
        cols["theta_hat"] = self.theta_hat
        if not (tuple(cols) == CSV_COLUMNS):
            raise InvariantError("tuple(cols) == CSV_COLUMNS")
        if self.axes != "ridelab":
            cols = dict(zip(csv_columns(self.axes), cols.values(), strict=True))
        return cols

    @property
    def all_columns(self) -> dict[str, np.ndarray]:
        """The contract columns followed by the controller's extra ones."""
        return {**self.columns, **self.extra}

    def to_frame(self) -> pd.DataFrame:
        """The contract columns (then the controller's extra ones) as a pandas DataFrame."""
        import pandas as pd

        return pd.DataFrame(self.all_columns)

    @cached_property
    def metrics(self) -> dict[str, Any]:
        """The ``metrics.json`` contract (plus extension keys), computed on first access, and
        ``"axes"``: the sign convention of the run (``convention``) and what theta and phi
        mean in it. The metrics are magnitudes; outside ridelab's axes they are computed on
        :meth:`in_axes` ``("ridelab")``, where the metrics module's geometry is written."""
        from ridelab.metrics import run_metrics

        out = run_metrics(self) if self.axes == "ridelab" else dict(self.in_axes("ridelab").metrics)
        out["axes"] = {"convention": self.axes, **_AXES_WORDS[self.axes]}
        return out
