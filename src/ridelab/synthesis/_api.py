"""The entry points: :func:`design_hinf` (solve and certify) and :func:`load_or_design` (cached).

Both take the design's choices as one :class:`~ridelab.synthesis.DesignOptions` (``options``)
and/or as its field names as keywords (``force_limit=1500.0``), which are applied to it; a
keyword that is no option is a ConfigError, never ignored.
"""

from __future__ import annotations

import dataclasses
import os
import warnings
from typing import Any

from ridelab.config import Config
from ridelab.errors import DesignError
from ridelab.synthesis._cache import DesignCache
from ridelab.synthesis._certify import certify_design
from ridelab.synthesis._design import Design, Solution
from ridelab.synthesis._lmi import solve_lmi
from ridelab.synthesis._request import DesignOptions, DesignRequest, make_request
from ridelab.synthesis._scaling import make_scaling

__all__ = ["check_design_model", "design_hinf", "load_or_design"]


def design_hinf(
    config: Config,
    options: DesignOptions | None = None,
    *,
    allow_uncertified: bool = False,
    **changes: Any,
) -> Design:
    """Solve the H-infinity virtual-force LMIs of spec Sec. 2 and certify the result.

    Parameters
    ----------
    config : Config
        Only ``vehicle`` (through its model matrices), ``controller.sigma`` and ``design`` are
        used.
    options : DesignOptions, optional
        The design's choices; default: every one from ``config``. An option left at
        :data:`FROM_CONFIG` comes from ``config``; an explicit ``None`` switches a constraint
        off.
    allow_uncertified : bool
        Return a design that failed certification (``certified=False``) instead of raising.
    **changes
        Options by name, applied to ``options`` (see :class:`DesignOptions` for each one's
        meaning, unit and config default):

        force_limit : float or None
            Actuator-force limit per actuator (N); ``None`` solves the paper's unbounded
            problem, which is never certified without a control penalty.
        disturbance : {"lumped", "road"}
            ``lumped``: identity input, the paper's choice; ``road``: input matrix Bw (per
            metre of road).
        sigma : float
            Disturbance-energy level of the constraint LMIs (-).
        y_max : float or None
            Suspension-space limit of the constraints (6) (m); ``None`` switches (6) off.
        control_penalty : float or None
            rho in the performance output z = [C1 x; rho F] (m/N).
        gamma_relax : float
            delta >= 0: after min gamma, re-solve at gamma = (1 + delta) gamma_min
            minimising the guaranteed peak force; 0 = off.
        solver : str
            ``"CLARABEL"`` (interior point, via cvxpy).
        scaling : {"auto", "model", "balance", "none"}
            Coordinates of the solve; the result is SI
            anyway.

    Returns
    -------
    Design

    Raises
    ------
    ConfigError
        Invalid option (negative sigma, zero y_max, unknown disturbance, no such option ...).
    DesignError
        Infeasible problem (naming the constraint set), a model no gain can stabilise, a
        solver failure, or a design that is not certified (unless ``allow_uncertified``).

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> d = design_hinf(load_config("sun2013-quarter"))
    >>> d.certified, d.H.shape, d.closed_loop_hinf <= d.gamma
    (True, (1, 4), True)
    """
    request = make_request(config, options, **changes)
    return _enforce(solve_and_certify(request), allow_uncertified)


def load_or_design(
    config: Config,
    options: DesignOptions | None = None,
    *,
    use_cache: bool = True,
    cache_dir: str | os.PathLike[str] | None = None,
    allow_uncertified: bool = False,
    **changes: Any,
) -> Design:
    """:func:`design_hinf` through the disk cache.

    ``options``, ``allow_uncertified`` and the option keywords (``**changes``) are those of
    :func:`design_hinf`.

    With ``config.design.source = "full-car"`` (a half car) the design is solved (or loaded)
    on the full car the half car projects and projected onto it
    (:func:`ridelab.synthesis.project_to_half_car`; a ``force_limit`` given here is per axle).

    Parameters
    ----------
    config : Config
        The design model (as :func:`design_hinf`).
    options : DesignOptions, optional
        The design's choices (as :func:`design_hinf`).
    use_cache : bool
        False forces a solve (``--no-cache``); the result is still written to the cache.
    cache_dir : path-like, optional
        Cache directory; default ``$RIDELAB_CACHE_DIR`` or ``~/.cache/ridelab/designs``.
    allow_uncertified : bool
        Return a design that failed certification instead of raising.
    **changes
        Options by name (``force_limit=1500.0``, N ...; see :func:`design_hinf`).

    Returns
    -------
    Design
        With ``from_cache=True`` when it was loaded rather than solved. A cached entry keeps
        its certificate and original ``solve_time_s``; uncertified entries are subject to
        ``allow_uncertified`` exactly like fresh ones.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> cfg = load_config("sun2013")
    >>> d = load_or_design(cfg)                  # solved once (about 1 s), then cached
    >>> d.certified, d.H.shape, d.force_limit    # force limit in N
    (True, (4, 14), 2000.0)
    >>> again = load_or_design(cfg)
    >>> again.from_cache, bool((again.H == d.H).all())
    (True, True)
    >>> load_or_design(cfg, force_limit=1500.0).force_limit     # another design, another key
    1500.0
    """
    options = DesignOptions.make(options, changes)
    if config.design.source == "full-car":
        # designed on the full car the half car projects; its own call caches that design
        from ridelab.synthesis._projection import (
            half_force_limit,
            project_to_half_car,
            unfold_half_car,
        )

        full = load_or_design(
            unfold_half_car(config),
            options.replace(force_limit=half_force_limit(options.force_limit)),
            use_cache=use_cache,
            cache_dir=cache_dir,
            allow_uncertified=True,
        )
        return _enforce(project_to_half_car(full, config), allow_uncertified)
    cache = DesignCache(cache_dir)
    memo_key = (config, options, str(cache.directory))
    if use_cache and (hit := _recall(memo_key, cache)) is not None:
        return _enforce(hit, allow_uncertified)
    request = make_request(config, options)
    if use_cache:
        cached = cache.load(request)
        if cached is not None:
            _remember(memo_key, cached, cache)
            return _enforce(cached, allow_uncertified)
    design = solve_and_certify(request)
    try:
        cache.save(design)
    except OSError as exc:
        # The design itself is fine; not being able to cache it must not fail the run.
        warnings.warn(
            f"could not write the design cache in {cache.directory}: {exc}; set "
            "RIDELAB_CACHE_DIR to a writable directory",
            UserWarning,
            stacklevel=2,
        )
    else:
        _remember(memo_key, dataclasses.replace(design, from_cache=True), cache)
    return _enforce(design, allow_uncertified)


_MEMO: dict[tuple, tuple[Design, tuple[int, int, int, int]]] = {}
_MEMO_SIZE = 64


def _stamp(cache: DesignCache, key: str) -> tuple[int, int, int, int] | None:
    """(mtime, size) of both cache files of ``key``, None if either is missing."""
    try:
        a, b = (os.stat(p) for p in cache.paths(key))
    except OSError:
        return None
    return a.st_mtime_ns, a.st_size, b.st_mtime_ns, b.st_size


def _remember(key: tuple, design: Design, cache: DesignCache) -> None:
    """Keep a design that is in the cache for this process: a repeated ``simulate`` by name
    then skips building the request, hashing its matrices and reading the cache files. The
    files' stamps are kept with it, so an entry changed or removed on disk is read again."""
    stamp = _stamp(cache, design.key)
    if stamp is None:
        return
    if len(_MEMO) >= _MEMO_SIZE:
        _MEMO.pop(next(iter(_MEMO)))
    _MEMO[key] = (design, stamp)


def _recall(key: tuple, cache: DesignCache) -> Design | None:
    hit = _MEMO.get(key)
    if hit is None:
        return None
    design, stamp = hit
    if _stamp(cache, design.key) != stamp:
        del _MEMO[key]
        return None
    return design


def solve_and_certify(request: DesignRequest) -> Design:
    """The design ``request`` asks for: solved (:func:`~ridelab.synthesis._lmi.solve_lmi`)
    and certified (:class:`~ridelab.synthesis.Certificate`), whatever the verdict."""
    scaling = make_scaling(request)
    sol = solve_lmi(request, scaling)
    solution = Solution(
        H=sol.H,
        P=sol.P,
        X=sol.X,
        gamma=sol.gamma,
        gamma_min=sol.gamma_min,
        status=sol.status,
        solve_time_s=sol.solve_time_s,
        iterations=sol.iterations,
        scaling=scaling,
    )
    # certified from what the design keeps (H, P, X, gamma), as a cache load re-certifies it
    certificate = certify_design(
        request,
        scaling,
        H=solution.H,
        P=solution.P,
        X=solution.X,
        gamma=solution.gamma,
        status=solution.status,
    )
    return Design(request, solution, certificate)


def _enforce(design: Design, allow_uncertified: bool) -> Design:
    if design.certified or allow_uncertified:
        return design
    reasons = "; ".join(design.failures)
    raise DesignError(
        f"the design is not certified: {reasons}. Pass allow_uncertified=True (on the command "
        "line: --allow-uncertified) to get it anyway, flagged certified=False"
    )


_MODEL_CHECKS: dict[tuple[str, Config], tuple[str, dict[str, Any]] | None] = {}
"""check_design_model's answers by (design key, config): both are immutable, and one run
asks twice (setup_loop, then the registry's factory)."""


def check_design_model(design: Any, config: Config) -> dict[str, Any]:
    """Check that ``design`` was solved for ``config``'s model; its identity for a run's facts.

    A :class:`Design` carries its request, whose key hashes the model matrices: the request
    ``config``'s car makes with the design's own options must have that key. Any other
    object with ``H`` and ``P`` cannot be checked and is recorded as such.

    Parameters
    ----------
    design
        A :class:`Design`, or any object with the gain ``H`` and the Lyapunov matrix ``P``.
    config
        The design model the design is about to be used for.

    Returns
    -------
    dict
        ``{"key": design.key, "checked": True}``, or ``{"key": None, "checked": False}`` for
        an object that is not a Design.

    Raises
    ------
    DesignError
        The design was solved for another model: the message names the differing vehicle
        parameters (or the model matrices) and the intended form, ``config=`` the design's
        model and ``plant=`` the car to simulate.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> d = load_or_design(load_config("sun2013-quarter"))
    >>> check_design_model(d, load_config("sun2013-quarter"))["checked"]
    True
    >>> check_design_model(d, load_config("sun2013-quarter", {"vehicle.M": 400.0}))
    Traceback (most recent call last):
    ...
    ridelab.errors.DesignError: the design (key ...) was solved for another model than config: ...
    """
    from ridelab.synthesis._request import model_mismatch

    request = getattr(design, "request", None)
    if not (isinstance(design, Design) and isinstance(request, DesignRequest)):
        return {"key": None, "checked": False}
    memo = (design.key, config)  # setup_loop and then the controller's factory both ask
    if memo not in _MODEL_CHECKS:
        if len(_MODEL_CHECKS) >= 256:
            _MODEL_CHECKS.clear()
        _MODEL_CHECKS[memo] = model_mismatch(request, config)
    mismatch = _MODEL_CHECKS[memo]
    if mismatch is not None:
        what, overrides = mismatch
        example = f" (here plant={overrides!r})" if overrides else ""
        raise DesignError(
            f"the design (key {design.key}) was solved for another model than config: "
            f"{what}; to run a design on another car, pass config= the model it was solved "
            f"for and plant= the car to simulate{example}"
        )
    return {"key": design.key, "checked": True}
