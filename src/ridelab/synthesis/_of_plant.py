"""The generalised plant of output-feedback H-infinity synthesis (continuous time)::

    x' = A x  + B1 w  + B2 u
    z  = C1 x + D11 w + D12 u        (performance outputs, nz)
    y  = C2 x + D21 w + D22 u        (measurements, ny)

its checks, its split from a python-control ``StateSpace``, and the PBH tests that say which
unstable modes no controller can reach or see.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ridelab.errors import DesignError

_PBH_RTOL = 1e-9
"""PBH rank test: [A - lambda I, B2] is rank deficient when its smallest singular value is below
1e-9 times its norm."""

_FIELDS = ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21", "D22")


@dataclass(frozen=True, eq=False)
class GeneralisedPlant:
    """A continuous-time generalised plant (module docstring), all matrices 2-D float arrays.

    Shapes: A (n, n), B1 (n, nw), B2 (n, nu), C1 (nz, n), C2 (ny, n), D11 (nz, nw),
    D12 (nz, nu), D21 (ny, nw), D22 (ny, nu); n, nw, nu, nz, ny >= 1. Units are the user's
    (SI in ridelab); the arrays are copied and made read-only.

    Raises
    ------
    DesignError
        A matrix is not 2-D, not finite, or has a shape that does not fit the others.

    Examples
    --------
    The unstable first-order plant x' = x + w1 + u, z = [x; u], y = x + w2:

    >>> import numpy as np
    >>> P = GeneralisedPlant(A=[[1.0]], B1=[[1.0, 0.0]], B2=[[1.0]], C1=[[1.0], [0.0]],
    ...                      C2=[[1.0]], D11=np.zeros((2, 2)), D12=[[0.0], [1.0]],
    ...                      D21=[[0.0, 1.0]], D22=[[0.0]])
    >>> P.n_states, P.n_w, P.n_u, P.n_z, P.n_y
    (1, 2, 1, 2, 1)
    >>> P.A.flags.writeable
    False
    """

    A: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    C1: np.ndarray
    C2: np.ndarray
    D11: np.ndarray
    D12: np.ndarray
    D21: np.ndarray
    D22: np.ndarray

    def __post_init__(self) -> None:
        for name in _FIELDS:
            raw = getattr(self, name)
            try:
                arr = np.array(raw, dtype=float)
            except (TypeError, ValueError):
                raise DesignError(
                    f"plant matrix {name} is not a real numeric array (got {type(raw).__name__})"
                ) from None
            if arr.ndim != 2:
                raise DesignError(f"plant matrix {name} must be 2-D, got shape {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise DesignError(f"plant matrix {name} has non-finite entries (nan or inf)")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        n = self.A.shape[0]
        if self.A.shape != (n, n) or n == 0:
            raise DesignError(f"plant matrix A must be square and non-empty, got {self.A.shape}")
        nw, nu = self.B1.shape[1], self.B2.shape[1]
        nz, ny = self.C1.shape[0], self.C2.shape[0]
        expected = {
            "B1": (n, nw),
            "B2": (n, nu),
            "C1": (nz, n),
            "C2": (ny, n),
            "D11": (nz, nw),
            "D12": (nz, nu),
            "D21": (ny, nw),
            "D22": (ny, nu),
        }
        for name, shape in expected.items():
            if getattr(self, name).shape != shape:
                raise DesignError(
                    f"plant matrix {name} has shape {getattr(self, name).shape}, expected "
                    f"{shape} (n={n} states, nw={nw}, nu={nu}, nz={nz}, ny={ny})"
                )
        for label, size in (("w", nw), ("u", nu), ("z", nz), ("y", ny)):
            if size == 0:
                raise DesignError(f"the generalised plant has no {label} channel (size 0)")

    @property
    def n_states(self) -> int:
        """n, the plant (and controller) order."""
        return int(self.A.shape[0])

    @property
    def n_w(self) -> int:
        """Number of exogenous inputs w."""
        return int(self.B1.shape[1])

    @property
    def n_u(self) -> int:
        """Number of control inputs u."""
        return int(self.B2.shape[1])

    @property
    def n_z(self) -> int:
        """Number of performance outputs z."""
        return int(self.C1.shape[0])

    @property
    def n_y(self) -> int:
        """Number of measurements y."""
        return int(self.C2.shape[0])

    @classmethod
    def from_statespace(cls, sys: Any, n_meas: int, n_con: int) -> GeneralisedPlant:
        """Split a python-control ``StateSpace`` as ``control.hinfsyn(P, nmeas, ncon)`` does.

        The last ``n_meas`` outputs are y and the last ``n_con`` inputs are u (w and z first).

        Parameters
        ----------
        sys : control.StateSpace
            Continuous time (``dt == 0``).
        n_meas, n_con : int
            Number of measurements and of controls; each at least 1 and below the number of
            outputs and inputs respectively.

        Raises
        ------
        DesignError
            Not a continuous-time state space, or n_meas / n_con out of range.
        """
        try:
            A, B, C, D = (np.array(getattr(sys, k), dtype=float) for k in "ABCD")
        except (AttributeError, TypeError, ValueError):
            raise DesignError(
                f"plant must be a GeneralisedPlant or a control.StateSpace, got "
                f"{type(sys).__name__}"
            ) from None
        dt = getattr(sys, "dt", 0)
        if dt not in (0, None) and dt is not False:
            raise DesignError(f"plant must be continuous time (dt = 0), got dt = {dt!r}")
        if A.ndim != 2 or B.ndim != 2 or C.ndim != 2 or D.ndim != 2:
            raise DesignError("plant state-space matrices must be 2-D")
        n_out, n_in = D.shape
        _check_count("n_meas", n_meas, n_out, "outputs")
        _check_count("n_con", n_con, n_in, "inputs")
        nz, nw = n_out - n_meas, n_in - n_con
        return cls(
            A=A,
            B1=B[:, :nw],
            B2=B[:, nw:],
            C1=C[:nz, :],
            C2=C[nz:, :],
            D11=D[:nz, :nw],
            D12=D[:nz, nw:],
            D21=D[nz:, :nw],
            D22=D[nz:, nw:],
        )

    def with_d22(self, D22: np.ndarray) -> GeneralisedPlant:
        """The same plant with another D22 (shape (ny, nu))."""
        kw = {name: getattr(self, name) for name in _FIELDS}
        kw["D22"] = D22
        return GeneralisedPlant(**kw)


def _check_int(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise DesignError(f"{name} must be an integer, got {value!r}")


def _check_count(name: str, value: Any, total: int, what: str) -> None:
    _check_int(name, value)
    if not 1 <= value <= total - 1:
        raise DesignError(
            f"{name} = {value} out of range: the plant has {total} {what}, so {name} must be "
            f"between 1 and {total - 1} (at least one exogenous/performance channel must remain)"
        )


def _as_plant(plant: Any, n_meas: int, n_con: int) -> GeneralisedPlant:
    if isinstance(plant, GeneralisedPlant):
        _check_int("n_meas", n_meas)
        _check_int("n_con", n_con)
        if n_meas != plant.n_y:
            raise DesignError(
                f"n_meas = {n_meas} does not match plant.C2, which has {plant.n_y} rows"
            )
        if n_con != plant.n_u:
            raise DesignError(
                f"n_con = {n_con} does not match plant.B2, which has {plant.n_u} columns"
            )
        return plant
    return GeneralisedPlant.from_statespace(plant, n_meas, n_con)


def _pbh_failures(p: GeneralisedPlant) -> list[str]:
    """Unstable (Re >= 0) modes that B2 cannot reach or C2 cannot see (PBH rank tests)."""
    out: list[str] = []
    n = p.n_states
    for lam in np.linalg.eigvals(p.A):
        if lam.real < -1e-9 * max(1.0, abs(lam)):
            continue
        Mb = np.hstack([p.A - lam * np.eye(n), p.B2])
        Mc = np.vstack([p.A - lam * np.eye(n), p.C2])
        for label, Mx in (("(A, B2) is not stabilisable", Mb), ("(C2, A) is not detectable", Mc)):
            s = np.linalg.svd(Mx, compute_uv=False)
            if s[min(Mx.shape) - 1] <= _PBH_RTOL * max(s[0], 1e-300):
                text = f"{label}: mode {lam.real:.4g}{lam.imag:+.4g}j"
                if text not in out:
                    out.append(text)
    return out
