"""The closed loop as ``s' = L s + Bw_s w + Bn nu``: the linear part the fast engine
integrates exactly, and its phi-function discretisation."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ridelab.actuators import ElectroHydraulic
from ridelab.controllers import Controller, ForceLoop, Ideal
from ridelab.simulation import _kernel as K
from ridelab.vehicles import Vehicle

__all__ = ["ClosedLoop", "closed_loop", "discretise"]


@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """Linear closed loop on ``s = [x; f; x_v]`` and the data the kernels need.

    Attributes
    ----------
    L : (ns, ns) closed-loop matrix at ``theta_ref``.
    Bw : (ns, m) road input matrix.
    Bn : (ns, na) residual input matrix (na = 0 without hydraulics).
    n_x, n_f, n_v : sizes of the car state, force and spool blocks.
    prm : scalar parameters of the actuator kernel (see ``_kernel.P_*``), or None.
    """

    L: np.ndarray
    Bw: np.ndarray
    Bn: np.ndarray
    n_x: int
    n_f: int
    n_v: int
    prm: np.ndarray | None
    theta_ref: float

    @property
    def n_states(self) -> int:
        return self.n_x + self.n_f + self.n_v


def valve_law_cancels(actuator: ElectroHydraulic | None, controller: Controller) -> bool:
    """Whether the controller's inversion of the valve law (eq. 12) is exact on the plant:
    the same valve (A, kv, Ps) in design and plant, no spool lag, no travel limit. Then the
    delivered flow equals the command at every load (unsaturated) and the fast engine's
    residual is only the theta_hat drift and d; otherwise the load dependence of the square
    roots is in the residual too."""
    if controller.actuation != "valve" or actuator is None:
        return True
    pd_, pp = controller.actuator.params, actuator.params
    # to 1e-12: kv = mu / alpha of a plant built with theta1_overrides differs from the
    # design's by one rounding for some theta1, which is the same valve
    same = all(
        math.isclose(d, p, rel_tol=1e-12)
        for d, p in ((pd_.A, pp.A), (controller.actuator.kv, actuator.kv), (pd_.Ps, pp.Ps))
    )
    return same and pp.spool_tau == 0.0 and actuator.xv_limit == math.inf


def closed_loop(
    plant: Vehicle, actuator: ElectroHydraulic | None, controller: Controller, theta_ref: float
) -> ClosedLoop:
    """Assemble the linear closed loop of ``controller`` on the plant (``plant``, ``actuator``).

    For the valve-controlled loops the valve law is linearised at zero load pressure:
    command ``u = c_d eta`` with ``c_d = 1 / (A_d kv_d sqrt(Ps_d))`` (design actuator) and flow
    ``eta = c_p u`` with ``c_p = A_p kv_p sqrt(Ps_p)`` (plant actuator). Where design and
    plant actuator agree and the valve is unsaturated, the true flow equals the command and
    the residual is exactly the theta_hat-drift term plus the disturbance d.
    """
    n_x, m = plant.n_states, plant.n_corners
    Ap, Bp, Bw = plant.Ap, plant.Bp, plant.Bw
    if controller.actuation == "none":
        return ClosedLoop(Ap.copy(), Bw.copy(), np.zeros((n_x, 0)), n_x, 0, 0, None, 0.0)
    if controller.actuation == "force":
        assert isinstance(controller, Ideal)
        L = Ap + Bp @ controller.H
        return ClosedLoop(L, Bw.copy(), np.zeros((n_x, 0)), n_x, 0, 0, None, 0.0)
    assert isinstance(controller, ForceLoop) and actuator is not None
    law = controller.law_matrices()
    pd_, pp = controller.actuator.params, actuator.params
    c_d = 1.0 / (pd_.A * controller.actuator.kv * math.sqrt(pd_.Ps))
    c_p = pp.A * actuator.kv * math.sqrt(pp.Ps)
    theta1 = pp.alpha
    lag = pp.spool_tau > 0.0
    n_v = m if lag else 0
    ns = n_x + m + n_v
    K_ref = law.K0 + law.K1 / theta_ref  # eta_ref = K_ref [x; f]
    L = np.zeros((ns, ns))
    L[:n_x, :n_x] = Ap
    L[:n_x, n_x : n_x + m] = Bp
    f_rows = slice(n_x, n_x + m)
    L[f_rows, :n_x] = -theta1 * pp.A**2 * plant.C2dot
    L[f_rows, f_rows] = -theta1 * pp.Ctp * np.eye(m)
    if lag:
        v_rows = slice(n_x + m, ns)
        L[f_rows, v_rows] = theta1 * c_p * np.eye(m)
        L[v_rows, : n_x + m] = c_d * K_ref / pp.spool_tau
        L[v_rows, v_rows] = -np.eye(m) / pp.spool_tau
        rho = c_p
    else:
        rho = c_p * c_d
        L[f_rows, : n_x + m] += theta1 * rho * K_ref
    Bn = np.zeros((ns, m + n_v))
    Bn[n_x:, :] = np.eye(m + n_v)
    Bw_s = np.zeros((ns, m))
    Bw_s[:n_x] = Bw
    prm = np.zeros(K.N_PRM)
    prm[K.P_THETA1] = theta1
    prm[K.P_A_D], prm[K.P_KV_D], prm[K.P_PS_D] = pd_.A, controller.actuator.kv, pd_.Ps
    prm[K.P_XV_MAX] = actuator.xv_limit
    prm[K.P_A_P], prm[K.P_KV_P], prm[K.P_PS_P] = pp.A, actuator.kv, pp.Ps
    prm[K.P_RHO], prm[K.P_CD] = rho, c_d
    prm[K.P_TAU] = pp.spool_tau
    prm[K.P_DAMP] = pp.d_amp
    prm[K.P_R] = controller.adaptation_gain
    prm[K.P_TH_MIN], prm[K.P_TH_MAX] = controller.gains.theta_min, controller.gains.theta_max
    prm[K.P_TH_REF] = theta_ref
    prm[K.P_CROB] = controller.robust_gain
    prm[K.P_MATCHED] = float(valve_law_cancels(actuator, controller))
    return ClosedLoop(L, Bw_s, Bn, n_x, m, n_v, prm, float(theta_ref))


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
    Bw[:, i]``; ``Gn1T = (phi_1(hL) h Bn)^T``, ``Gn2T = (phi_2(hL) h Bn)^T``."""

    PhiT: np.ndarray
    GT: np.ndarray
    Gn1T: np.ndarray
    Gn2T: np.ndarray

    @property
    def Phi(self) -> np.ndarray:
        return self.PhiT.T


_DISCRETE_CACHE: dict[bytes, Discrete] = {}
_DISCRETE_CACHE_SIZE = 64


def discretise(loop: ClosedLoop, h: float) -> Discrete:
    """Exact discretisation of ``loop`` for step ``h`` (s), memoised on the matrices' bytes
    (repeated runs of one closed loop - benchmarks, sweeps - skip the matrix exponentials)."""
    key = b"".join([np.float64(h).tobytes(), loop.L.tobytes(), loop.Bw.tobytes(), loop.Bn.tobytes(),
                    np.int64(loop.Bn.shape[1]).tobytes()])  # fmt: skip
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
    disc = Discrete(
        PhiT=np.ascontiguousarray(blocks[0].T),
        GT=np.ascontiguousarray(G.transpose(2, 0, 1)),
        Gn1T=np.ascontiguousarray(Gn1.T),
        Gn2T=np.ascontiguousarray(Gn2.T),
    )
    if len(_DISCRETE_CACHE) >= _DISCRETE_CACHE_SIZE:
        _DISCRETE_CACHE.pop(next(iter(_DISCRETE_CACHE)))
    _DISCRETE_CACHE[key] = disc
    return disc
