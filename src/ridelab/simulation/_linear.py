"""The engine's closed loop: the controller's linear loop on the plant
(:mod:`ridelab.controllers._linear_loop`) with the parameter vector of the compiled
actuator kernels, and its phi-function discretisation."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.linalg

from ridelab.actuators import ElectroHydraulic
from ridelab.controllers import Controller
from ridelab.controllers._linear_loop import (
    LinearLoop,
    LoopScalars,
    linear_loop,
    linear_loops,
    valve_law_cancels,
)
from ridelab.simulation import _kernel as K
from ridelab.vehicles import Vehicle

__all__ = ["ClosedLoop", "closed_loop", "closed_loops", "discretise", "valve_law_cancels"]


@dataclass(frozen=True, eq=False)
class ClosedLoop(LinearLoop):
    """The linear loop (:class:`~ridelab.controllers._linear_loop.LinearLoop`: blocks, input
    and output maps, see there) as the fast engine runs it.

    Attributes
    ----------
    prm : the force loop's :class:`~ridelab.controllers._linear_loop.LoopScalars` in the
        layout of the actuator kernel's parameter vector (``_kernel.P_*``), or None without
        hydraulics. Derived, so a ``dataclasses.replace`` of the loop cannot leave it stale.
    """

    @classmethod
    def of(cls, loop: LinearLoop) -> ClosedLoop:
        """``loop`` as the engine's closed loop (the same matrices, not copied)."""
        return cls(**{f.name: getattr(loop, f.name) for f in dataclasses.fields(loop)})

    @cached_property
    def prm(self) -> np.ndarray | None:
        return None if self.scalars is None else kernel_parameters(self.scalars, self.theta_ref)


def kernel_parameters(s: LoopScalars, theta_ref: float) -> np.ndarray:
    """The actuator kernel's parameter vector (``_kernel.N_PRM``,) of a force loop linearised
    at the estimate ``theta_ref`` (N/m^5)."""
    prm = np.zeros(K.N_PRM)
    prm[K.P_THETA1] = s.theta1
    prm[K.P_A_D], prm[K.P_KV_D], prm[K.P_PS_D] = s.A_d, s.kv_d, s.Ps_d
    prm[K.P_XV_MAX] = s.xv_max
    prm[K.P_A_P], prm[K.P_KV_P], prm[K.P_PS_P] = s.A_p, s.kv_p, s.Ps_p
    prm[K.P_RHO], prm[K.P_CD] = s.rho, s.c_d
    prm[K.P_TAU] = s.spool_tau
    prm[K.P_DAMP] = s.d_amp
    prm[K.P_R] = s.adaptation_gain
    prm[K.P_TH_MIN], prm[K.P_TH_MAX] = s.theta_min, s.theta_max
    prm[K.P_TH_REF] = theta_ref
    prm[K.P_CROB] = s.robust_gain
    prm[K.P_MATCHED] = float(s.matched)
    return prm


def closed_loop(
    plant: Vehicle, actuator: ElectroHydraulic | None, controller: Controller, theta_ref: float
) -> ClosedLoop:
    """The closed loop of ``controller`` on the plant (``plant``, ``actuator``), a force loop
    linearised at ``theta_ref`` (N/m^5): :func:`~ridelab.controllers._linear_loop.linear_loop`
    with the kernels' parameters."""
    return ClosedLoop.of(linear_loop(plant, actuator, controller, theta_ref))


def closed_loops(
    plant: Vehicle,
    actuator: ElectroHydraulic | None,
    controller: Controller,
    theta_refs: Sequence[float],
) -> list[ClosedLoop]:
    """:func:`closed_loop` at each estimate of ``theta_refs``, each equal to it to the bit,
    built once but for what the estimate enters
    (:func:`~ridelab.controllers._linear_loop.linear_loops`): what a margin search asks for
    at every plant point."""
    return [ClosedLoop.of(loop) for loop in linear_loops(plant, actuator, controller, theta_refs)]


def phi_blocks(A: np.ndarray, B: np.ndarray, order: int) -> list[np.ndarray]:
    """``[e^A, phi_1(A) B, ..., phi_order(A) B]`` from one matrix exponential.

    phi_0(z) = e^z and phi_{j+1}(z) = (phi_j(z) - 1/j!)/z; the blocks are read off the first
    block row of ``expm`` of the augmented matrix ``[[A, B, 0..], [0, 0, I, ..], ..., [0..]]``
    (Sidje 1998, Thm. 1), which needs no inverse of A (A may be singular: passive car).
    """
    n, k = B.shape
    size = n + order * k
    M = np.zeros((size, size))
    M[:n, :n] = A
    M[:n, n : n + k] = B
    for j in range(order - 1):
        r = n + j * k
        M[r : r + k, r + k : r + 2 * k] = np.eye(k)
    E = scipy.linalg.expm(M)
    return [E[:n, :n]] + [E[:n, n + j * k : n + (j + 1) * k] for j in range(order)]


@dataclass(frozen=True, eq=False)
class Discrete:
    """Per-step matrices of the exponential integrator for step length h, stored transposed
    (C order) as the kernels read them: ``PhiT = e^{hL}^T``; ``GT[i, j] = j! phi_{j+1}(hL) h
    Bw[:, i]``; ``Gn1T = (phi_1(hL) h Bn)^T``, ``Gn2T = (phi_2(hL) h Bn)^T``; ``GhT =
    (phi_1(hL) h Bh)^T`` (the exact response to an input held over the step)."""

    PhiT: np.ndarray
    GT: np.ndarray
    Gn1T: np.ndarray
    Gn2T: np.ndarray
    GhT: np.ndarray

    @property
    def Phi(self) -> np.ndarray:
        return self.PhiT.T

    def step(self, h: float) -> K.Step:
        """These matrices as the kernels' record of a step of length ``h`` (the one this
        discretisation was formed for)."""
        return K.Step(h, self.PhiT, self.GT, self.Gn1T, self.Gn2T, self.GhT)


_DISCRETE_CACHE: dict[bytes, Discrete] = {}
_DISCRETE_CACHE_SIZE = 256  # a plant with tyre contact has 3 x 2^m (48) per loop


def discretise(loop: ClosedLoop, h: float) -> Discrete:
    """Exact discretisation of ``loop`` for step ``h`` (s), memoised on the matrices' bytes
    (repeated runs of one closed loop - benchmarks, sweeps - skip the matrix exponentials)."""
    Bh = loop.Bh if loop.Bh is not None else np.zeros((loop.n_states, 0))
    key = b"".join([np.float64(h).tobytes(), loop.L.tobytes(), loop.Bw.tobytes(), loop.Bn.tobytes(),
                    np.int64(loop.Bn.shape[1]).tobytes(), Bh.tobytes(),
                    np.int64(Bh.shape[1]).tobytes()])  # fmt: skip
    hit = _DISCRETE_CACHE.get(key)
    if hit is not None:
        return hit
    A = h * loop.L
    blocks = phi_blocks(A, h * loop.Bw, 4)
    G = np.stack([math.factorial(j) * blocks[j + 1] for j in range(4)])  # (4, ns, m)
    na = loop.Bn.shape[1]
    if na:
        nb = phi_blocks(A, h * loop.Bn, 2)
        Gn1, Gn2 = nb[1], nb[2]
    else:
        Gn1 = Gn2 = np.zeros((loop.n_states, 0))
    Gh = phi_blocks(A, h * Bh, 1)[1] if Bh.shape[1] else np.zeros((loop.n_states, 0))
    disc = Discrete(
        PhiT=np.ascontiguousarray(blocks[0].T),
        GT=np.ascontiguousarray(G.transpose(2, 0, 1)),
        Gn1T=np.ascontiguousarray(Gn1.T),
        Gn2T=np.ascontiguousarray(Gn2.T),
        GhT=np.ascontiguousarray(Gh.T),
    )
    if len(_DISCRETE_CACHE) >= _DISCRETE_CACHE_SIZE:
        _DISCRETE_CACHE.pop(next(iter(_DISCRETE_CACHE)))
    _DISCRETE_CACHE[key] = disc
    return disc
