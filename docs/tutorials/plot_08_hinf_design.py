"""
Design an H-infinity gain and read its certificate
==================================================

The paper's controllers track a virtual force ``Fa = H x`` whose gain comes from the LMIs
of its Lemma 1. :func:`ridelab.design_hinf` solves them, with a limit on each actuator's
force, which makes the problem well posed. It then checks the result by methods that do not
use the LMI solver's claims. The result, a :class:`~ridelab.synthesis.Design`, is three
records: the request (the model matrices and the
:class:`~ridelab.synthesis.DesignOptions`), the solution (``H``, ``P``, gamma) and the
:class:`~ridelab.synthesis.Certificate`.

:func:`ridelab.load_or_design` does the same through a disk cache; it is what
:func:`ridelab.simulate` uses. This page calls :func:`ridelab.design_hinf`, which always
solves: about a second for the full car.
"""

# %%
# Solve for the paper's full car with the options its config gives (here
# ``design.force_limit = 2000`` N per actuator and the "lumped" disturbance).
import matplotlib.pyplot as plt
import numpy as np

import ridelab
from ridelab.synthesis import DesignOptions

cfg = ridelab.load_config("sun2013")
design = ridelab.design_hinf(cfg)
print(design.options)
print(design.summary())

# %%
# The certificate, check by check. The design is ``certified`` only when none failed; a
# design that fails raises a :class:`~ridelab.DesignError` unless ``allow_uncertified``.
c = design.certificate
print(f"closed loop Hurwitz:  max Re eig(Ap + Bp H) = {c.max_real_eig:.3f} 1/s  (< 0)")
print(
    f"norm <= gamma:        ||T_wz||_inf = {c.closed_loop_hinf:.4g} <= gamma = {design.gamma:.4g}"
    f"  (dense sweep: {c.sweep_peak:.4g}; {c.hinf_method})"
)
print("LMI blocks, largest eigenvalue of each (all < 0):")
for block, value in c.lmi_residuals.items():
    print(f"    {block:14s} {value:.3g}")
print(f"suspension-space margins (m): {np.round(c.space_margins, 9)}")
print(f"force margins (N):            {np.round(c.force_margins, 6)}")
print(f"cond(X) = {c.cond_X:.3g} (scaled {c.cond_X_scaled:.3g}); failures: {c.failures}")

# %%
# The margins are tiny because both constraints are active: the optimum uses all of the
# suspension space and all of the force the LMIs allow, for the energy bound ``sigma``.
# The norm the certificate computes is easy to see for yourself: the largest singular
# value of ``T_wz(j w) = Cz (j w I - Ap - Bp H)^-1 Bd`` on a frequency grid, built from the
# request's own matrices.


def singular_values(d, w):
    """Largest singular value of the design's disturbance-to-performance channel at w (rad/s)."""
    r = d.request
    A = r.Ap + r.Bp @ d.H
    C = r.Cz + r.Dz @ d.H
    n = A.shape[0]
    G = np.stack([C @ np.linalg.solve(1j * wk * np.eye(n) - A, r.Bd) for wk in w])
    return np.linalg.svd(G, compute_uv=False)[:, 0]


w = np.geomspace(0.1, 1e3, 600)
sv = singular_values(design, w)
print(
    f"grid peak {sv.max():.5g} at {w[sv.argmax()]:.3g} rad/s; certificate {c.closed_loop_hinf:.5g}"
)

# %%
# Change an option: half the force per actuator. Options are one frozen object; pass it,
# or pass its fields as keywords (``ridelab.design_hinf(cfg, force_limit=1000.0)``). A
# keyword that is no option is refused, never ignored.
tight = ridelab.design_hinf(cfg, DesignOptions(force_limit=1000.0))
for label, d in (("2000 N", design), ("1000 N", tight)):
    print(
        f"force_limit {label}: gamma {d.gamma:.4f}, norm {d.closed_loop_hinf:.4f}, "
        f"|H|max {d.h_max:.3g}, max Re eig {d.max_real_eig:.2f} 1/s, certified {d.certified}"
    )

# %%
# Less force buys a smaller gain at the price of a higher bound and norm (the body is
# damped less). Without any force limit or control penalty the problem is the paper's
# ill-posed one: minimising gamma drives the gain to infinity. The certificate says so.
loose = ridelab.design_hinf(cfg, force_limit=None, allow_uncertified=True)
print("certified:", loose.certified)
for reason in loose.failures:
    print(" -", reason)

# %%
# The two certified gains: their singular values under their gamma (the LMI bound is
# conservative, about 30x above the norm here), and what each does to the car. The heave
# transmissibility of :func:`ridelab.frequency_response` with the ``ideal`` controller,
# which applies ``H x`` exactly, against the passive car.
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.4))
for i, (label, d) in enumerate((("2000 N", design), ("1000 N", tight))):
    ax1.loglog(w, singular_values(d, w), color=f"C{i}", label=f"force_limit {label}")
    ax1.axhline(d.gamma, color=f"C{i}", ls="--", lw=0.8)
ax1.set_xlabel("frequency (rad/s)")
ax1.set_ylabel("largest singular value of T_wz")
ax1.set_title("norm <= gamma (dashed)")
ax1.legend(fontsize="small")

freqs = np.geomspace(0.3, 30.0, 300)
for label, controller, d in (
    ("passive", "passive", None),
    ("2000 N", "ideal", design),
    ("1000 N", "ideal", tight),
):
    fr = ridelab.frequency_response(
        cfg, controller, design=d, freqs=freqs, inputs=["heave"], outputs=["heave"]
    )
    ax2.loglog(freqs, fr.magnitude("heave", "heave"), label=label)
ax2.set_xlabel("frequency (Hz)")
ax2.set_ylabel("body heave / road heave (m/m)")
ax2.set_title("heave transmissibility")
ax2.legend(fontsize="small")
fig.tight_layout()
