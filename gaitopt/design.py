"""Hand design: the base placement (and optionally the link lengths) that lets an object gait.

Given the object (ellipse ``a``, ``b``, m), the friction angle ``mu_deg`` (deg) and the number
of fingers ``M``, :func:`design` chooses the finger bases: polar angle ``psi_i`` and radius
``R_i`` per finger (not necessarily evenly spaced), each ``S_i`` x-axis pointing at the object
centre (the base orientation does not matter: :mod:`gaitopt.core.placement`). With
``links="free"`` it also chooses ``len1`` and ``len2`` in ``[1x, 2x]`` of the paper's
(:data:`LINK_BOUNDS`).

Score, compared in this order (:class:`Scores`):

1. ``viable``: the viability kernel of the ``ours_viable`` Grasp Select
   (:func:`gaitopt.primitives.viability.viability_kernel`, the grid and the executor model the
   kinematic closed loop uses: 2 deg contacts, 1 deg angles, limits declared 1.5 deg early) is
   non-empty, i.e. a sustained gait exists in the model; ``viable_states`` counts it.
2. ``margin_deg``: the smallest friction-cone margin along the best gait, the largest ``m``
   (deg, bisection to :data:`MARGIN_TOL_DEG`, at most ``mu / 2``) for which the kernel at
   friction ``mu - m`` is still non-empty (on the search grid): a gait exists whose every grasp
   is ``m`` inside the cone, which a physical plant needs (``docs/pybullet.md``).
3. ``rotation_per_switch_deg``: the rotation per grasp switch of the *claimed gait*, a walk on
   the kernel (:func:`kernel_gait`) that at each switch takes the landing with the largest
   rotation whose successor is viable, from the viable state with the largest such rotation,
   until ``GAIT_DEG`` of rotation.

Search. The placement is a point of the unit cube (:func:`_hand_of`: per finger the offset of
``psi_i`` from even spacing within ``+-ANGLE_SPREAD_DEG``, and ``R_i`` as a fraction of
:func:`gaitopt.core.hand.base_radius_window`; finger 0 stays at ``psi0 = 90`` deg since a
global turn only shifts ``phi``). ``scipy.optimize.minimize`` (Nelder-Mead, bounded) maximizes
the viable fraction of the kernel on a coarse grid (:data:`SEARCH_GRID`: 4 deg contacts, 2 deg
angles, 0.6 s per kernel), plus a small term for the rotation still achievable where the
kernel is empty (so the search is not flat where no gait exists), from the evenly spaced
default placement and from one shifted start. Placements whose bases come closer than the
fingers' reach (``2 (len1 + len2 + link_radius)``, where fingers could collide, which the
kernel does not model) score nothing. The best :data:`FINALISTS` distinct candidates and the
evenly spaced default are then scored in full (the closed loop's kernels, the margin ladder on
the same grid), ranked lexicographically, and (``verify``, the default) the best viable one is
run in the kinematic closed loop for :data:`VERIFY_DEG`: a candidate whose run fails counts as
not viable and the next is run (the kernel leaves finger-finger clearance out, and Table II 2.2
had a viable candidate that stopped at 320 deg). The JSON names the winner and why the
runner-up lost.

Cache. A design is a JSON file under :func:`cache_dir` named by the SHA-256 of its inputs
(object, friction, M, links, fingers, direction, :data:`DESIGN_VERSION`), so a campaign
designs each cell once; :func:`design` reads it back instead of searching.

What the score leaves out: finger-finger collisions during a placement are not in the kernel
(the minimum base distance above excludes them for the designs it admits), and the kernel is
for one direction (``direction``, default +1, counter-clockwise, the default run's).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gaitopt.core import se2
from gaitopt.core.hand import (
    DEFAULT_LEN1,
    DEFAULT_LEN2,
    DEFAULT_LINK_RADIUS,
    DEFAULT_THETA2_MAX,
    DEFAULT_THETA_PRESET,
    Hand,
    base_radius_window,
)
from gaitopt.core.shapes import Ellipse
from gaitopt.errors import InputError

__all__ = ["Design", "Scores", "cache_dir", "design", "design_hand", "kernel_gait"]

_SRC = "gaitopt design"
#: bumped whenever the search or the score changes, so old cache files are not read
DESIGN_VERSION = 2
#: link-length bounds of ``links="free"``, as multiples of the paper's (len1 = .02, len2 = .01 m)
LINK_BOUNDS = (1.0, 2.0)
#: how far (deg) each base's polar angle may move from even spacing
ANGLE_SPREAD_DEG = 25.0
#: kernel of the search: ``(n_u, n_phi)`` grid (4 deg contacts and angles), no early limit
#: declaration, nearest-angle successors (0.35 s per kernel; an optimistic surrogate)
SEARCH_GRID = (90, 90)
#: the closed loop's kernels, in the order the run API tries them: ``(early_deg, n_u)``
#: (1 deg angles; 2 deg contacts at 1.5 deg early, 1 deg contacts below 1 deg:
#: ``gaitopt.sim.prims.VIABLE_FINE``)
RUN_KERNELS = ((1.5, 180), (0.0, 360))
#: radius fractions (of the base radius window) of the scan that starts the search
RADIUS_SCAN = (0.1, 0.3, 0.5, 0.7, 0.85, 0.95)
#: candidates scored in full after the search (besides the evenly spaced default)
FINALISTS = 1
#: friction margins (deg) tried for score 2, in order, on the grid that found the gait
MARGIN_LADDER_DEG = (3.0, 8.0)
#: rotation (deg) of the claimed gait walked on the kernel
GAIT_DEG = 720.0
#: rotation (deg) of the closed-loop check of a design's claim
VERIFY_DEG = 720.0
#: objective evaluations of each Nelder-Mead start (beyond the initial simplex)
MAX_EVALS = 8
#: finger models: ``(theta_preset, theta2_max)`` rad; ``paper2012`` is the reproduction
#: hand's WS_LIMIT (``gaitopt.core.hands``)
FINGERS = {"default": (DEFAULT_THETA_PRESET, DEFAULT_THETA2_MAX),
           "paper2012": (math.radians(3.0), math.pi)}


@dataclass(frozen=True)
class Scores:
    """A placement's scores (module docstring), in comparison order."""

    viable: bool
    margin_deg: float
    rotation_per_switch_deg: float
    viable_states: int
    search_viable_fraction: float
    #: the closed-loop check of the claim (``verify``): what it did, or None if not run
    closed_loop: str | None = None

    def key(self) -> tuple[float, float, float, float]:
        """Lexicographic key (larger is better)."""
        return (float(self.viable), round(self.margin_deg, 6),
                round(self.rotation_per_switch_deg, 6), float(self.viable_states))


@dataclass(frozen=True)
class Design:
    """A designed hand: per-finger polar angle ``psi_deg`` (deg) and radius ``R_m`` (m) of the
    bases about the object centre, the link lengths (m), the finger model, the scores, the
    claimed gait (``gait``: switches, rotation, per-switch rotations in deg), the runner-up and
    why it lost, and how the search went (``search``)."""

    a: float
    b: float
    mu_deg: float
    M: int
    links: str
    fingers: str
    direction: int
    psi_deg: list[float]
    R_m: list[float]
    len1: float
    len2: float
    theta_preset_deg: float
    theta2_max_deg: float
    scores: dict[str, Any]
    gait: dict[str, Any]
    runner_up: dict[str, Any] | None
    search: dict[str, Any]

    def hand(self) -> Hand:
        """The :class:`~gaitopt.core.hand.Hand` of this design."""
        return _hand(self.psi_deg, self.R_m, self.len1, self.len2,
                     math.radians(self.theta_preset_deg), math.radians(self.theta2_max_deg))

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Design:
        return cls(**d)


def cache_dir() -> Path:
    """Directory of cached designs: ``$GAITOPT_DESIGN_CACHE``, else
    ``$XDG_CACHE_HOME/gaitopt/designs`` (``~/.cache/gaitopt/designs``)."""
    env = os.environ.get("GAITOPT_DESIGN_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "gaitopt" / "designs"


def _hand(psi_deg: list[float], R_m: list[float], len1: float, len2: float,
          theta_preset: float, theta2_max: float) -> Hand:
    bases = [se2.g(R * math.cos(math.radians(p)), R * math.sin(math.radians(p)),
                   math.radians(p) + math.pi) for p, R in zip(psi_deg, R_m, strict=True)]
    return Hand(np.stack(bases), len1, len2, theta_preset, theta2_max, DEFAULT_LINK_RADIUS)


def _hand_of(x: np.ndarray, shape: Ellipse, M: int, links: str,
             fingers: str) -> tuple[Hand, list[float], list[float], float, float]:
    """The hand of a point ``x`` of the unit cube (module docstring, "Search"): ``M - 1``
    angle offsets, ``M`` radius fractions, then (``links="free"``) two link scales."""
    x = np.clip(np.asarray(x, float), 0.0, 1.0)
    if links == "free":
        s1, s2 = (LINK_BOUNDS[0] + (LINK_BOUNDS[1] - LINK_BOUNDS[0]) * v for v in x[-2:])
        len1, len2 = DEFAULT_LEN1 * s1, DEFAULT_LEN2 * s2
    else:
        len1, len2 = DEFAULT_LEN1, DEFAULT_LEN2
    lo, hi = base_radius_window(shape, len1, len2, DEFAULT_LINK_RADIUS)
    psi = [90.0] + [(90.0 + 360.0 * k / M + ANGLE_SPREAD_DEG * (2.0 * x[k - 1] - 1.0)) % 360.0
                    for k in range(1, M)]
    R = [lo + (hi - lo) * float(v) for v in x[M - 1: 2 * M - 1]]
    tp, t2 = FINGERS[fingers]
    return _hand(psi, R, len1, len2, tp, t2), psi, R, len1, len2


def _even_x(M: int, links: str) -> np.ndarray:
    return np.array([0.5] * (M - 1) + [0.5] * M + ([0.0, 0.0] if links == "free" else []))


def _fingers_clear(hand: Hand) -> bool:
    p = hand.base_positions
    d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1)
    d = d[~np.eye(hand.M, dtype=bool)]
    return bool(np.all(d > 2.0 * (hand.len1 + hand.len2 + hand.link_radius)))


def _search_kernel(hand: Hand, shape: Ellipse, mu_deg: float, direction: int) -> Any:
    """The search's surrogate kernel (:data:`SEARCH_GRID`), built outside the process cache."""
    from gaitopt.primitives.viability import ViabilityKernel

    n_u, n_phi = SEARCH_GRID
    return ViabilityKernel(hand, shape, mu_deg, direction, n_u, n_phi, 0.0, math.radians(0.5),
                           math.radians(1.0), 5e-4, 4 * math.pi, (0.0, 0.0), n_u, False,
                           False, 0.0).build()


def _run_kernel(hand: Hand, shape: Ellipse, mu_deg: float, direction: int, early_deg: float,
                n_u: int) -> Any:
    """The kernel the closed loop builds at this early declaration and contact grid (the
    process cache: a run in the same process reuses it)."""
    from gaitopt.primitives.viability import viability_kernel

    return viability_kernel(hand, shape, mu_deg, direction, early=math.radians(early_deg),
                            resample=math.radians(0.5), n_u=n_u, n_phi=360, n_db=n_u)


def kernel_gait(k: Any, rotation_deg: float = GAIT_DEG) -> dict[str, Any]:
    """The claimed gait of kernel ``k``: from the viable state whose best viable choice turns
    the object most, repeatedly the choice with the largest rotation whose successors are all
    viable, until ``rotation_deg``. Returns ``{"switches", "rotation_deg",
    "rotation_per_switch_deg", "steps_deg"}`` (empty gait for an empty kernel)."""
    src, dst, adv = k.edges
    V = k.value.reshape(-1)
    if src.size == 0 or not np.isinf(V).any():
        return {"switches": 0, "rotation_deg": 0.0, "rotation_per_switch_deg": 0.0,
                "steps_deg": []}
    good = np.isinf(V[src]) & np.all(np.isinf(V[dst]), axis=0)
    best = np.full(V.size, -1.0)
    arg = np.full(V.size, -1, dtype=np.int64)
    idx = np.nonzero(good)[0]
    order = idx[np.argsort(adv[idx], kind="stable")]
    best[src[order]] = adv[order]  # the last write per state is its largest advance
    arg[src[order]] = order
    z = int(np.argmax(best))
    total, steps = 0.0, list[float]()
    goal = math.radians(rotation_deg)
    while total < goal and arg[z] >= 0 and len(steps) < 10000:
        e = int(arg[z])
        steps.append(math.degrees(float(adv[e])))
        total += float(adv[e])
        z = int(dst[0, e])
    n = len(steps)
    return {"switches": n, "rotation_deg": math.degrees(total),
            "rotation_per_switch_deg": math.degrees(total) / n if n else 0.0,
            "steps_deg": [round(s, 3) for s in steps]}


def _search_value(k: Any) -> float:
    """The search objective (to maximize): the viable fraction of the surrogate kernel, plus
    small terms for the longest and the mean rotation still achievable (so that the search
    is not flat where the surrogate has no gait)."""
    V = k.value
    frac = float(np.isinf(V).mean())
    fin = V[np.isfinite(V)]
    w_max = float(fin.max() / k.cap) if fin.size else 0.0
    w_mean = float(fin.mean() / k.cap) if fin.size else 0.0
    return frac + 1e-2 * w_max + 1e-3 * w_mean


def _full_scores(hand: Hand, shape: Ellipse, mu_deg: float, direction: int,
                 search_value: float) -> tuple[Scores, dict[str, Any]]:
    """Scores on the closed loop's kernels (:data:`RUN_KERNELS`, the first non-empty one),
    the claimed gait on it, and the margin ladder on the same grid."""
    k = None
    used = RUN_KERNELS[0]
    for early, n_u in RUN_KERNELS:
        k = _run_kernel(hand, shape, mu_deg, direction, early, n_u)
        used = (early, n_u)
        if int(k.stats["viable"]) > 0:
            break
    nv = int(k.stats["viable"]) if k is not None else 0
    gait = kernel_gait(k) if k is not None else kernel_gait_empty()
    gait.update({"early_deg": used[0], "n_u": used[1]})
    margin = 0.0
    if nv > 0:
        for m in MARGIN_LADDER_DEG:
            if m >= mu_deg / 2 or int(_run_kernel(hand, shape, mu_deg - m, direction, used[0],
                                                  used[1]).stats["viable"]) == 0:
                break
            margin = m
    return Scores(nv > 0, margin, gait["rotation_per_switch_deg"], nv, search_value), gait


def kernel_gait_empty() -> dict[str, Any]:
    """The claimed gait of an empty kernel."""
    return {"switches": 0, "rotation_deg": 0.0, "rotation_per_switch_deg": 0.0, "steps_deg": []}


def _closed_loop(cand: tuple[Any, ...], a: float, b: float, mu_deg: float, M: int,
                 direction: int) -> dict[str, Any]:
    """Run the kinematic closed loop (Gait Controller, ``ours``) with a candidate's hand."""
    from gaitopt.sim.api import RunConfig, run

    hand = _hand(list(cand[3]), list(cand[4]), cand[5], cand[6], *FINGERS[cand[7]])
    s = run(RunConfig(plant="kinematic", a=a, b=b, mu_deg=mu_deg, M=M, frames=False,
                      rotation_deg=direction * VERIFY_DEG), hand=hand).summary()
    return {"works": bool(s["works"]), "net_rotation_deg": round(float(s["net_rotation_deg"]), 2),
            "grasp_switches": int(s["grasp_switches"]), "stop_reason": s["stop_reason"],
            "failure": (s["primitive_failures"][0]["detail"] if s["primitive_failures"]
                        else None)}


def _why_lost(w: Scores, r: Scores) -> str:
    if r.closed_loop is not None and r.closed_loop.startswith("fails"):
        return f"its claimed gait is not reproduced by the kinematic closed loop ({r.closed_loop})"
    if w.viable != r.viable:
        return "its viability kernel is empty (no sustained gait in the model)"
    if round(w.margin_deg, 6) != round(r.margin_deg, 6):
        return (f"smaller friction-cone margin along its best gait: {r.margin_deg:.2f} deg "
                f"against {w.margin_deg:.2f} deg")
    if round(w.rotation_per_switch_deg, 6) != round(r.rotation_per_switch_deg, 6):
        return (f"less rotation per grasp switch: {r.rotation_per_switch_deg:.2f} deg against "
                f"{w.rotation_per_switch_deg:.2f} deg")
    return f"fewer viable states: {r.viable_states} against {w.viable_states}"


def _check(a: float, b: float, mu_deg: float, M: int, links: str, fingers: str,
           direction: int) -> tuple[float, float, float, int]:
    for name, v in (("a", a), ("b", b)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InputError(name, v, "must be a positive finite length (m)", _SRC)
    if not (isinstance(mu_deg, (int, float)) and math.isfinite(mu_deg) and 0 < mu_deg < 90):
        raise InputError("mu", mu_deg, "friction angle must be in (0, 90) deg", _SRC)
    if isinstance(M, bool) or int(M) != M or not 3 <= int(M) <= 6:
        raise InputError("M", M, "must be an integer in 3..6", _SRC)
    if links not in ("paper", "free"):
        raise InputError("links", links, "valid: paper, free", _SRC)
    if fingers not in FINGERS:
        raise InputError("fingers", fingers, f"valid: {', '.join(FINGERS)}", _SRC)
    if direction not in (1, -1):
        raise InputError("direction", direction, "must be +1 or -1", _SRC)
    return float(a), float(b), float(mu_deg), int(M)


def cache_key(a: float, b: float, mu_deg: float, M: int, links: str = "paper",
              fingers: str = "default", direction: int = 1, max_evals: int = MAX_EVALS,
              verify: bool = True) -> str:
    """SHA-256 (hex) of a design's inputs and :data:`DESIGN_VERSION`."""
    inputs: dict[str, Any] = {"a": round(float(a), 9), "b": round(float(b), 9),
                              "mu_deg": round(float(mu_deg), 6), "M": int(M), "links": links,
                              "fingers": fingers, "direction": int(direction),
                              "version": DESIGN_VERSION}
    if max_evals != MAX_EVALS:
        inputs["max_evals"] = int(max_evals)
    if not verify:
        inputs["unverified"] = True
    return hashlib.sha256(json.dumps(inputs, sort_keys=True).encode()).hexdigest()


def design(a: float, b: float, mu_deg: float, M: int = 3, links: str = "paper",
           fingers: str = "default", direction: int = 1, cache: bool = True,
           progress: Any = None, max_evals: int = MAX_EVALS, verify: bool = True) -> Design:
    """Design the hand for the ellipse ``a``, ``b`` (m) at friction angle ``mu_deg`` (deg)
    with ``M`` fingers (module docstring). ``links``: ``"paper"`` (the paper's lengths) or
    ``"free"`` (also chosen, within :data:`LINK_BOUNDS`); ``fingers``: a :data:`FINGERS`
    model; ``direction`` +1/-1 the rotation the kernel is for; ``cache``: read and write
    :func:`cache_dir`. ``progress(text)`` is called at each stage. ``max_evals``: objective
    evaluations of each Nelder-Mead start beyond its initial simplex (part of the cache key
    when it is not the default). ``verify``: check each viable candidate, best first, with a
    kinematic closed-loop run of :data:`VERIFY_DEG` (:func:`gaitopt.sim.api.run`); one that
    fails counts as not viable (``search["closed_loop_checks"]``). Bad input raises
    :class:`InputError`; an object no base in the radius window can reach raises it too
    (param ``shape``)."""
    from scipy.optimize import minimize

    a, b, mu_deg, M = _check(a, b, mu_deg, M, links, fingers, direction)
    if isinstance(max_evals, bool) or not isinstance(max_evals, int) or max_evals < 0:
        raise InputError("max_evals", max_evals, "must be an integer >= 0", _SRC)
    say = progress if progress is not None else (lambda _t: None)
    key = cache_key(a, b, mu_deg, M, links, fingers, direction, max_evals, verify)
    path = cache_dir() / f"{key}.json"
    if cache and path.is_file():
        try:
            d = Design.from_json(json.loads(path.read_text()))
            say(f"cached design {path}")
            return d
        except (OSError, ValueError, TypeError):
            pass  # an unreadable cache file is designed again and overwritten
    shape = Ellipse(a, b)
    lo, hi = base_radius_window(shape)
    if lo > hi and links == "paper":
        raise InputError("shape", shape, f"unreachable by the paper's links: base radius window "
                         f"[{lo:.4f}, {hi:.4f}] m is empty", _SRC)
    t0 = time.perf_counter()
    evals: dict[tuple[float, ...], float] = {}

    def value(x: np.ndarray) -> float:
        xk = tuple(round(float(v), 4) for v in np.clip(x, 0.0, 1.0))
        if xk not in evals:
            try:
                hand = _hand_of(np.array(xk), shape, M, links, fingers)[0]
            except InputError:
                evals[xk] = 0.0
                return 0.0
            if not _fingers_clear(hand):
                evals[xk] = 0.0
            else:
                evals[xk] = _search_value(_search_kernel(hand, shape, mu_deg, direction))
        return -evals[xk]

    x_even = _even_x(M, links)
    dim = x_even.size
    # a scan of the common base radius (evenly spaced) picks the start of the local search
    say("search: base radius scan")
    scan = []
    for f in RADIUS_SCAN:
        x = x_even.copy()
        x[M - 1: 2 * M - 1] = f
        scan.append((-value(x), float(f)))
    best_f = max(scan)[1]
    x_scan = x_even.copy()
    x_scan[M - 1: 2 * M - 1] = best_f
    starts = [x_scan, np.clip(x_scan + np.where(np.arange(dim) < M - 1, 0.15, 0.0), 0, 1)]
    if links == "free":
        starts.append(np.clip(x_scan + np.r_[np.zeros(dim - 2), 0.5, 0.5], 0, 1))
    nm_runs = []
    for k, x0 in enumerate(starts):
        say(f"search: Nelder-Mead start {k + 1} of {len(starts)}")
        simplex = np.vstack([x0] + [np.clip(x0 + 0.25 * np.eye(dim)[i] * (1 if x0[i] < 0.75
                                                                          else -1), 0, 1)
                                    for i in range(dim)])
        r = minimize(value, x0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * dim,
                     options={"maxfev": max_evals + dim + 1, "initial_simplex": simplex,
                              "xatol": 1e-3, "fatol": 1e-6})
        nm_runs.append({"start": k, "best": -float(r.fun), "evals": int(r.nfev),
                        "message": str(r.message)})
    t_search = time.perf_counter() - t0
    ranked = sorted(evals.items(), key=lambda kv: -kv[1])
    finalists: list[tuple[float, ...]] = [tuple(round(float(v), 4) for v in x_even)]
    for xk, _v in ranked:
        if len(finalists) > FINALISTS:
            break
        if all(max(abs(p - q) for p, q in zip(xk, f, strict=True)) > 0.02 for f in finalists):
            finalists.append(xk)
    say(f"scoring {len(finalists)} finalists on the run grid")
    scored = []
    for xk in finalists:
        hand, psi, R, l1, l2 = _hand_of(np.array(xk), shape, M, links, fingers)
        if not _fingers_clear(hand):
            continue
        sc, gait = _full_scores(hand, shape, mu_deg, direction, evals.get(xk, 0.0))
        scored.append((sc, gait, xk, psi, R, l1, l2, fingers))
    scored.sort(key=lambda t: t[0].key(), reverse=True)
    # the claim is checked in the closed loop: a viable candidate whose kinematic run does
    # not turn VERIFY_DEG (the kernel leaves finger-finger clearance out) gives way to the
    # next; the record of each check is kept
    checks: list[dict[str, Any]] = []
    if verify:
        for n, cand in enumerate(scored):
            if not cand[0].viable:
                break
            say(f"closed-loop check of candidate {n + 1} ({VERIFY_DEG:g} deg, kinematic)")
            chk = _closed_loop(cand, a, b, mu_deg, M, direction)
            chk["candidate"] = n
            checks.append(chk)
            text = (f"{chk['net_rotation_deg']:.1f} deg, {chk['grasp_switches']} switches, "
                    f"{chk['stop_reason']}")
            if chk["works"]:
                scored[n] = (dataclasses.replace(cand[0], closed_loop=f"works: {text}"),
                             *cand[1:])
                break
            scored[n] = (dataclasses.replace(cand[0], viable=False,
                                             closed_loop=f"fails: {text} "
                                             f"({chk['failure']})"), *cand[1:])
        scored.sort(key=lambda t: t[0].key(), reverse=True)
    win = scored[0]
    runner = None
    if len(scored) > 1:
        r = scored[1]
        runner = {"psi_deg": r[3], "R_m": r[4], "len1": r[5], "len2": r[6],
                  "scores": asdict(r[0]), "evenly_spaced": r[2] == finalists[0],
                  "why_lost": _why_lost(win[0], r[0])}
    tp, t2 = FINGERS[fingers]
    d = Design(a, b, mu_deg, M, links, fingers, int(direction), [float(p) for p in win[3]],
               [float(v) for v in win[4]], float(win[5]), float(win[6]), math.degrees(tp),
               math.degrees(t2), asdict(win[0]), win[1], runner,
               {"optimizer": "scipy.optimize.minimize(Nelder-Mead, bounded)",
                "evaluations": len(evals), "starts": nm_runs, "search_s": round(t_search, 2),
                "total_s": round(time.perf_counter() - t0, 2),
                "evenly_spaced_won": win[2] == finalists[0],
                "search_grid": list(SEARCH_GRID), "run_kernels": [list(r) for r in RUN_KERNELS],
                "margin_ladder_deg": list(MARGIN_LADDER_DEG),
                "angle_spread_deg": ANGLE_SPREAD_DEG,
                "link_bounds": list(LINK_BOUNDS) if links == "free" else None,
                "cache_key": key, "closed_loop_checks": checks})
    if cache:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(json.dumps(d.to_json(), indent=1))
            tmp.replace(path)
        except OSError:
            pass  # a read-only cache only costs the next caller a new search
    return d


def design_hand(shape: Ellipse, M: int, mu_deg: float, fingers: str = "default") -> Hand:
    """The designed hand for ``shape`` at ``mu_deg`` (deg) with ``M`` fingers of model
    ``fingers``, from the cache or a new :func:`design` (the ``designed`` and
    ``designed_paper2012`` entries of :data:`gaitopt.core.hands.HANDS`)."""
    if not isinstance(shape, Ellipse):
        raise InputError("shape", shape, "the designer supports ellipses", "hand designed")
    return design(shape.a, shape.b, mu_deg, M, fingers=fingers).hand()
