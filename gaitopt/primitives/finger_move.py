"""FINGER_MOVE, ours: joint-path optimization with casadi (IPOPT), verified with python-fcl.

For one finger, ``K`` knots ``theta_0 .. theta_{K-1}`` (each ``[theta_1, theta_2]``, rad) with
linear interpolation in joint space between them. Two NLPs (place, lift), each built once per
process for given link lengths (casadi ``SX`` + ``nlpsol("ipopt")`` with a parameter vector
that carries the finger's base and the ellipse too, :class:`MoveNLP`, :func:`shared_nlp`), and
re-solved with new parameter values:

* ``place``: ``theta_0`` = current angles, ``theta_{K-2}`` = IK of the *approach point*
  ``x + d_app n_out`` (``d_app = link_radius + 2 mm`` outside the target contact ``x`` along
  the outward normal), ``theta_{K-1}`` = IK of the contact; the last interval is the approach;
* ``lift``: ``theta_0`` = current angles (tip on the contact), ``theta_1`` = the retreat knot
  (:func:`gaitopt.primitives.retreat.plan_retreat`: the IK of the approach point along the
  normal when that retreat obeys the retreat rule, else the shortest joint-space ray that does;
  the rule lets the capsules start overlapping as at a link-collision limit and requires their
  exact clearance to grow monotonically until clear, see :mod:`gaitopt.primitives.retreat` for
  why that is safe), ``theta_{K-1}`` = the finger's parking configuration
  (:func:`gaitopt.primitives.common.park_configuration`: clear of the disc the turning object
  sweeps, with ``|theta_2|`` well inside the WS limits).

Constraints on the free knots and on the midpoints of the knot intervals:
``|theta_2| <= theta2_max`` (fold-back limit, on the knots); clearance from the object for 8
points per configuration (4 along each link, the elbow and the tip
included) with the smooth conservative surrogate ``d(p) = (rho(p) - 1) min(a, b) >= r + m``,
``rho = sqrt((x/a)^2 + (y/b)^2)`` in the body frame (a lower bound on the true distance, see
:func:`gaitopt.primitives.common.surrogate_distance`); clearance from the other fingers' links
(parameters: their segments, only those within the finger's reach of its base, so one NLP is
kept per number of nearby segments) for 4 points per configuration, point-to-segment distance
``>= 2 r + m`` (clamped projection, ``fmin``/``fmax``); all clearances in mm for scaling.
Objective: the squared second differences (smoothness) plus ``1e-2`` times the squared first
differences (length).

Every solution is checked with :func:`gaitopt.primitives.verify.verify_path` (fcl capsules
against an fcl ellipsoid, dense sampling, tip contact excluded on the approach segment only). If
IPOPT fails or fcl finds contact closer than the stated ``margin``, the NLP is re-solved with the
next larger clearance ``m`` in ``nlp_margins`` and other initial guesses (the short and the long
way round in ``theta_1``); if none passes, a :class:`MoveFailure` says why.

Cheap tests first: a place's approach interval is fixed by the target (approach knot to
contact), so it is checked alone before any solve, and a way round whose approach fails is
never solved (on Table II row 1 this rules out 12 of 114 solves, every one of which failed the
check after IPOPT). The check is in process CPU ~1/10 of a solve, the solve ~25 ms.
"""

from __future__ import annotations

import math
import time
from typing import Any

import casadi as ca
import numpy as np

from gaitopt.core import se2
from gaitopt.core.hand import Hand
from gaitopt.core.shapes import Ellipse
from gaitopt.errors import InputError
from gaitopt.primitives.codegen import compiled_nlpsol
from gaitopt.primitives.collision import FclScene
from gaitopt.primitives.common import contact_u, elbow_of, park_configuration
from gaitopt.primitives.geometry import point_segment_distance
from gaitopt.primitives.registry import FINGER_MOVE
from gaitopt.primitives.retreat import plan_retreat
from gaitopt.primitives.state import HandState, MoveFailure, Trajectory
from gaitopt.primitives.verify import verify_path

__all__ = ["MoveNLP", "OursFingerMove", "approach_configs", "nlp_builds", "shared_nlp",
           "solve_counts"]

_SRC = "FingerMove(ours)"
#: constraints are clearances in millimetres: O(1) values keep IPOPT's barrier well scaled
#: (in metres its first barrier steps threw the path around the joint space)
_G_SCALE = 1e3


def _wrap_near(t: np.ndarray, ref: float) -> np.ndarray:
    """``t`` (2,) with ``theta_1`` shifted by a multiple of 2 pi to within pi of ``ref``."""
    out = np.array(t, float)
    out[0] = ref + math.atan2(math.sin(out[0] - ref), math.cos(out[0] - ref))
    out[1] = math.atan2(math.sin(out[1]), math.cos(out[1]))
    return out


def approach_configs(hand: Hand, shape: Ellipse, finger: int, pose: np.ndarray, u: float,
                     elbow: int, d_app: float) -> tuple[np.ndarray, np.ndarray] | None:
    """Joint angles (2,) at the contact ``x(u)`` and at an approach point ``d_app`` (m) away
    from it, object at ``pose``; ``None`` if no such pair is in reach on branch ``elbow``.

    The approach direction is the outward normal; when that point is out of reach (a finger at
    its workspace limit), the normal rotated by 20, 40, 60, 75 deg either way (still pointing
    out of the object) is tried in turn."""
    g_po = se2.g(*(float(v) for v in pose))
    x = se2.transform(g_po, shape.point(u))
    n_out = -se2.transform_vector(g_po, shape.normal(u))
    th_c = hand.ik(x, finger, elbow)
    if th_c is None:
        return None
    for deg in (0.0, 20.0, -20.0, 40.0, -40.0, 60.0, -60.0, 75.0, -75.0):
        d = se2.rot(math.radians(deg)) @ n_out
        th_a = hand.ik(x + d_app * d, finger, elbow)
        if th_a is not None:
            return th_c, th_a
    return None


def _config_constraints(hand: Hand, n_static: int, q: ca.SX, cx: ca.SX, cy: ca.SX, cp: ca.SX,
                        sp: ca.SX, margin: ca.SX, st: ca.SX,
                        geom: ca.SX) -> tuple[list[ca.SX], list[float]]:
    """Clearance constraints (mm-scaled, ``>= 0``) of one configuration ``q`` (2,) of a finger
    with ``hand``'s link lengths and radius: 8 link points against the object (``cx, cy``
    centre, ``cp, sp`` cos/sin of its angle) with the surrogate distance, 4 points against each
    of the ``n_static`` segments in ``st`` (4 per segment), with clearance ``margin`` (m).
    ``geom`` (7,): the finger's base ``ox, oy`` (m) and ``cos, sin`` of its angle, the object's
    semi-axes ``a, b`` and ``min(a, b)`` (m), so that one graph serves every finger and object.
    Returns ``(g, lbg)``."""
    ox, oy, c0, s0, sa, sb, rmin = (geom[k] for k in range(7))
    l1, l2 = hand.len1, hand.len2
    r = hand.link_radius
    gs: list[ca.SX] = []
    lbg: list[float] = []
    t1, t12 = q[0], q[0] + q[1]
    exs, eys = l1 * ca.cos(t1), l1 * ca.sin(t1)
    fxs, fys = exs + l2 * ca.cos(t12), eys + l2 * ca.sin(t12)
    ex, ey = ox + c0 * exs - s0 * eys, oy + s0 * exs + c0 * eys
    fx, fy = ox + c0 * fxs - s0 * fys, oy + s0 * fxs + c0 * fys
    pts = [(ox + f * (ex - ox), oy + f * (ey - oy)) for f in (0.25, 0.5, 0.75, 1.0)]
    pts += [(ex + f * (fx - ex), ey + f * (fy - ey)) for f in (0.25, 0.5, 0.75, 1.0)]
    for px, py in pts:
        bx = cp * (px - cx) + sp * (py - cy)
        by = -sp * (px - cx) + cp * (py - cy)
        rho = ca.sqrt((bx / sa) ** 2 + (by / sb) ** 2 + 1e-12)
        gs.append(_G_SCALE * ((rho - 1.0) * rmin - r - margin))
        lbg.append(0.0)
    for j in range(n_static):
        ax, ay, bx_, by_ = st[4 * j], st[4 * j + 1], st[4 * j + 2], st[4 * j + 3]
        dx, dy = bx_ - ax, by_ - ay
        den = dx * dx + dy * dy + 1e-12
        for px, py in (pts[1], pts[3], pts[5], pts[7]):
            tt = ((px - ax) * dx + (py - ay) * dy) / den
            tt = ca.fmin(ca.fmax(tt, 0.0), 1.0)
            qx, qy = px - ax - tt * dx, py - ay - tt * dy
            gs.append(_G_SCALE * (ca.sqrt(qx * qx + qy * qy + 1e-12) - 2 * r - margin))
            lbg.append(0.0)
    return gs, lbg


def _geometry(hand: Hand, shape: Ellipse, finger: int) -> np.ndarray:
    """The ``geom`` parameters (7,) of :func:`_config_constraints` for ``finger`` and ``shape``."""
    g = hand.bases[finger]
    return np.array([g[0, 2], g[1, 2], g[0, 0], g[1, 0], shape.a, shape.b,
                     min(shape.a, shape.b)], float)


class MoveNLP:
    """The trajectory NLP of one kind (``"place"`` / ``"lift"``) for fingers with ``hand``'s
    links, built once.

    Built directly as a casadi ``SX`` graph and an ``nlpsol("ipopt")`` instance whose parameter
    vector carries everything that changes between calls (the fixed knots, the object pose, the
    other fingers' segments, the clearance, the finger's base and the object's semi-axes), so
    one instance serves every finger of every hand with these links and every ellipse (a
    campaign worker builds it once, not once per run and finger), and a re-solve is only a
    numeric call (no graph
    rebuilding, which is what made ``Opti`` re-solves slow here). The fixed knots (start, approach
    knot, end) are substituted from the parameters, so the decision is the free knots only.
    Clearance constraints are imposed at every free knot *and* at the joint-space midpoint of every
    knot interval that has a free end (the executed path is the linear interpolation, and
    constraining knots alone lets an interval cut through the object).

    ``solve(th0, via, thK, pose, static, margin, guess, geom)``: ``th0, via, thK`` (2,) rad;
    ``pose`` (3,) object pose; ``static`` (S, 2, 2) other fingers' link segments in P (m);
    ``margin`` (m); ``guess`` (K, 2) rad; ``geom`` (7,) the finger and object
    (:func:`_geometry`). Returns ``(path (K, 2) | None, status, ms)``.
    """

    def __init__(self, hand: Hand, kind: str, K: int, n_static: int,
                 fast_build: bool = True) -> None:
        if kind not in ("place", "lift"):
            raise InputError("kind", kind, "must be 'place' or 'lift'", "MoveNLP")
        self.K, self.kind, self.n_static = K, kind, n_static
        nf = K - 3
        self.nf = nf
        x = ca.SX.sym("x", 2 * nf)
        n_p = 2 + 2 + 2 + 3 + 1 + 7 + 4 * max(n_static, 1)
        p = ca.SX.sym("p", n_p)
        th0, via, thK = p[0:2], p[2:4], p[4:6]
        cx, cy, ph, margin = p[6], p[7], p[8], p[9]
        geom = p[10:17]
        st = p[17:]
        free = [x[2 * k: 2 * k + 2] for k in range(nf)]
        if kind == "place":
            knots = [th0, *free, via, thK]
            approach = K - 2  # interval index (K-2 -> K-1)
        else:
            knots = [th0, via, *free, thK]
            approach = 0
        free_idx = set(range(1, K - 2)) if kind == "place" else set(range(2, K - 1))
        configs = [knots[k] for k in sorted(free_idx)]
        for k in range(K - 1):
            if k == approach or not ({k, k + 1} & free_idx):
                continue
            configs.append(0.5 * (knots[k] + knots[k + 1]))
        cp, sp = ca.cos(ph), ca.sin(ph)
        if fast_build:
            # the constraints of one configuration as an SX function, applied to every
            # configuration: the same scalar graph as building them one by one (inputs shared
            # the same way), at a fraction of the Python cost
            qs = ca.SX.sym("q", 2)
            cs = ca.SX.sym("c", 5)  # cx, cy, cos(phi), sin(phi), margin
            sts = ca.SX.sym("st", st.shape[0])
            gms = ca.SX.sym("geom", 7)
            g1, lbg1 = _config_constraints(hand, n_static, qs, cs[0], cs[1], cs[2], cs[3],
                                           cs[4], sts, gms)
            cfg_fun = ca.Function("cfg", [qs, cs, sts, gms], [ca.vertcat(*g1)])
            cvec = ca.vertcat(cx, cy, cp, sp, margin)
            gs = [cfg_fun(q, cvec, st, geom) for q in configs]
            lbg = lbg1 * len(configs)
        else:
            gs, lbg = [], []
            for q in configs:
                g1, lbg1 = _config_constraints(hand, n_static, q, cx, cy, cp, sp, margin, st,
                                               geom)
                gs += g1
                lbg += lbg1
        X = ca.horzcat(*knots).T  # (K, 2)
        acc = X[2:, :] - 2 * X[1:-1, :] + X[:-2, :]
        vel = X[1:, :] - X[:-1, :]
        f = ca.sumsqr(acc) + 1e-2 * ca.sumsqr(vel)
        self._X = ca.Function("X", [x, p], [X])
        self.g_fun = ca.Function("g", [x, p], [ca.vertcat(*gs)])
        self.f_fun = ca.Function("f", [x, p], [f])
        nlp = {"x": x, "p": p, "f": f, "g": ca.vertcat(*gs)}
        opts: dict[str, Any] = {
            "print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
            "ipopt.max_iter": 150, "ipopt.tol": 1e-6, "ipopt.acceptable_tol": 1e-4,
            "ipopt.acceptable_iter": 5, "ipopt.mu_init": 1e-3,
            "ipopt.mu_strategy": "adaptive"}
        name = f"move_{kind}_{n_static}_{K}"
        # compiled derivatives when GAITOPT_CODEGEN is on and a C compiler is there
        # (gaitopt.primitives.codegen); else casadi's own evaluation, with the same results
        compiled = compiled_nlpsol(name, nlp, opts)
        #: True when the solver runs compiled derivatives
        self.compiled = compiled is not None
        self.solver = compiled if compiled is not None else ca.nlpsol(name, "ipopt", nlp, opts)
        self.lbg = np.asarray(lbg)
        self.lbx = np.tile([-np.inf, -hand.theta2_max], nf)
        self.ubx = np.tile([np.inf, hand.theta2_max], nf)
        self.free_rows = sorted(free_idx)
        self.last_iters = -1
        self.last_cpu_ms = 0.0  #: process CPU time of the last solve (ms)

    def solve(self, th0: np.ndarray, via: np.ndarray, thK: np.ndarray, pose: np.ndarray,
              static: np.ndarray, margin: float, guess: np.ndarray,
              geom: np.ndarray) -> tuple[np.ndarray | None, str, float]:
        st = np.full((max(self.n_static, 1), 4), 1e3)  # far away when absent
        if self.n_static:
            st[: len(static)] = np.asarray(static, float).reshape(-1, 4)
        pv = np.concatenate([th0, via, thK, pose, [margin], geom, st.ravel()])
        x0 = np.asarray(guess, float)[self.free_rows].ravel()
        t0, c0 = time.perf_counter(), time.process_time()
        res = self.solver(x0=x0, p=pv, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=np.inf)
        ms = (time.perf_counter() - t0) * 1e3
        self.last_cpu_ms = (time.process_time() - c0) * 1e3
        stats = self.solver.stats()
        status = str(stats.get("return_status", "unknown"))
        self.last_iters = int(stats.get("iter_count", -1))
        _SOLVES["solves"] += 1
        _SOLVES["wall_ms"] += ms
        _SOLVES["cpu_ms"] += self.last_cpu_ms
        _SOLVES["iters"] += max(self.last_iters, 0)
        if not stats.get("success", False):
            return None, status, ms
        path = np.asarray(self._X(res["x"], pv), float).reshape(self.K, 2)
        return path, status, ms


#: MoveNLPs built in this process, by everything their graph depends on (:func:`shared_nlp`)
_NLP_CACHE: dict[tuple[object, ...], MoveNLP] = {}
_NLP_CACHE_MAX = 96
_NLP_BUILDS = [0]


def nlp_builds() -> int:
    """How many :class:`MoveNLP` this process has built through :func:`shared_nlp`."""
    return _NLP_BUILDS[0]


#: process totals of the NLP solves: count, wall ms, CPU ms, IPOPT iterations
_SOLVES = {"solves": 0, "wall_ms": 0.0, "cpu_ms": 0.0, "iters": 0}


def solve_counts() -> dict[str, float]:
    """Totals of every :meth:`MoveNLP.solve` in this process (``solves``, ``wall_ms``,
    ``cpu_ms``, ``iters``): a benchmark takes the difference over a run."""
    return dict(_SOLVES)


def shared_nlp(hand: Hand, kind: str, K: int, n_static: int) -> MoveNLP:
    """The :class:`MoveNLP` of these link lengths, radius and fold-back limit, kind, ``K`` and
    ``n_static``, built once per process (building one takes ~0.2 s CPU, mostly casadi's
    derivative generation; a re-solve is a numeric call). Every finger, object and run with
    these links shares it (a campaign worker builds two or three in all); a solve uses only its
    arguments, so sharing changes no result."""
    key = (hand.len1, hand.len2, hand.link_radius, hand.theta2_max, kind, int(K),
           int(n_static))
    nlp = _NLP_CACHE.get(key)
    if nlp is None:
        if len(_NLP_CACHE) >= _NLP_CACHE_MAX:
            _NLP_CACHE.pop(next(iter(_NLP_CACHE)))  # oldest first
        nlp = _NLP_CACHE[key] = MoveNLP(hand, kind, K, n_static)
        _NLP_BUILDS[0] += 1
    return nlp


def _guess(th0: np.ndarray, via: np.ndarray, thK: np.ndarray, K: int, kind: str) -> np.ndarray:
    if kind == "place":
        s = np.linspace(0.0, 1.0, K - 1)[:, None]
        return np.vstack([th0 + s * (via - th0), thK[None]])
    s = np.linspace(0.0, 1.0, K - 1)[:, None]
    return np.vstack([th0[None], via + s * (thK - via)])


class OursFingerMove:
    """Our Finger Move for one hand and object. Options: ``K`` knots; ``margin`` (m) the stated
    clearance every returned path has under the fcl check; ``nlp_margins`` (m) the clearances
    tried in the NLP, in order; ``d_app`` (m) approach distance (default ``r + 2 mm``);
    ``K_fine``: when every solution at ``K`` knots fails the fcl check, the NLP is solved once
    more with this many knots (None: not). The NLP constrains the clearance at its knots only,
    and a path whose knots clear the object can still cut it between them (Table II 2.1 in
    pybullet: a lift at 380.6 deg, all 20-knot paths inside the object between knots, a
    30-knot path clear); the finer NLP is built only when it is needed."""

    def __init__(self, hand: Hand, shape: Ellipse, K: int = 20, margin: float = 5e-4,
                 nlp_margins: tuple[float, ...] = (1e-3, 2e-3, 3.5e-3),
                 d_app: float | None = None, K_fine: int | None = 40,
                 **_: object) -> None:
        if not isinstance(shape, Ellipse):
            raise InputError("shape", shape, "Finger Move supports Ellipse objects", _SRC)
        if int(K) != K or K < 5:
            raise InputError("K", K, "must be an integer >= 5", _SRC)
        if not (math.isfinite(margin) and margin >= 0):
            raise InputError("margin", margin, "must be >= 0 (m)", _SRC)
        if K_fine is not None and (int(K_fine) != K_fine or K_fine <= K):
            raise InputError("K_fine", K_fine, f"must be an integer > K = {K} (or None)", _SRC)
        self.hand, self.shape, self.K = hand, shape, int(K)
        self.K_fine = None if K_fine is None else int(K_fine)
        self.margin = float(margin)
        self.nlp_margins = tuple(float(m) for m in nlp_margins)
        self.d_app = hand.link_radius + 2e-3 if d_app is None else float(d_app)
        self.scene = FclScene(shape.a, shape.b, hand.link_radius)
        self._nlps: dict[tuple[str, int, int], MoveNLP] = {}
        self._geom = [_geometry(hand, shape, f) for f in range(hand.M)]
        #: place attempts ruled out by the approach check before any NLP solve
        self.approach_rejects = 0
        self._park: dict[int, np.ndarray] = {}

    def park(self, finger: int, center: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
        """Parking configuration (2,) rad of ``finger`` (cached)."""
        if finger not in self._park:
            self._park[finger] = park_configuration(self.hand, self.shape, finger, center)
        return self._park[finger]

    def _nlp(self, kind: str, n_static: int, K: int | None = None) -> MoveNLP:
        K = self.K if K is None else K
        key = (kind, n_static, K)
        if key not in self._nlps:
            self._nlps[key] = shared_nlp(self.hand, kind, K, n_static)
        return self._nlps[key]

    def _near_segments(self, state: HandState, finger: int) -> np.ndarray:
        """The other fingers' link segments (S, 2, 2) that this finger can come near: within
        its reach plus two radii and the largest NLP clearance of its base (the others cannot
        be touched and carry no constraint; the fcl check still sees every finger)."""
        base = self.hand.bases[finger, :2, 2]
        reach = self.hand.reach_max + 2 * self.hand.link_radius + max(self.nlp_margins)
        segs = []
        for k in range(self.hand.M):
            if k == finger:
                continue
            for sg in self.hand.capsules(state.theta[k], k):
                d = float(point_segment_distance(base, sg[0], sg[1]))
                if d <= reach:
                    segs.append(sg)
        return np.asarray(segs).reshape(-1, 2, 2)

    def _check_finger(self, state: HandState, finger: int) -> None:
        if state.M != self.hand.M:
            raise InputError("state.theta", state.theta.shape, f"hand has {self.hand.M} fingers",
                             _SRC)
        if not (isinstance(finger, int | np.integer) and 0 <= int(finger) < self.hand.M):
            raise InputError("finger", finger, f"must be in 0..{self.hand.M - 1}", _SRC)

    def _run(self, state: HandState, finger: int, kind: str, th0: np.ndarray,
             via: np.ndarray, thK: np.ndarray) -> Trajectory | MoveFailure:
        pose = np.asarray(state.pose, float)
        others = [k for k in range(self.hand.M) if k != finger]
        static = self._near_segments(state, finger)
        statics = [(k, np.asarray(state.theta[k])) for k in others]
        via = _wrap_near(via, float(th0[0]))
        thK = _wrap_near(thK, float(via[0]))
        ends = [(via, thK)]
        # the long way round in theta_1 as an alternative homotopy class
        alt_via = via.copy()
        alt_thK = thK.copy()
        if kind == "place":
            shift = -2 * math.pi * math.copysign(1.0, via[0] - th0[0])
            alt_via[0] += shift
            alt_thK[0] += shift
        else:
            alt_thK[0] += -2 * math.pi * math.copysign(1.0, thK[0] - via[0])
        ends.append((alt_via, alt_thK))
        if kind == "place":
            # the approach interval (via -> contact) is fixed by the parameters: when it fails
            # the check, every NLP solution with these ends fails it too (cheap test first)
            ends = [(v, tK) for v, tK in ends
                    if self._approach_clear(state, finger, v, tK, statics)]
            if not ends:
                self.approach_rejects += 1
                return MoveFailure("collides",
                                   f"the approach of finger {finger} to its contact fails the "
                                   f"fcl check at margin {self.margin} m (no NLP solved)",
                                   finger)
        total_ms = total_cpu = 0.0
        solves = 0
        statuses: list[str] = []
        n_collide = 0
        # the K-knot NLP at every clearance, both ways round; if some of its solutions failed
        # the fcl check (a path can cut the object between the knots the NLP constrains),
        # the finer NLP once, at the first clearance
        tries = [(self.K, m, v, tK) for m in self.nlp_margins for v, tK in ends]
        if self.K_fine is not None:
            tries += [(self.K_fine, self.nlp_margins[0], v, tK) for v, tK in ends]
        for K, m, v, tK in tries:
            if K != self.K and n_collide == 0:
                break
            nlp = self._nlp(kind, len(static), K)
            guess = _guess(th0, v, tK, K, kind)
            path, status, ms = nlp.solve(th0, v, tK, pose, static, m, guess,
                                         self._geom[finger])
            total_ms += ms
            total_cpu += nlp.last_cpu_ms
            solves += 1
            statuses.append(status)
            if path is None:
                continue
            chk = verify_path(self.hand, self.shape, self.scene, finger, path, pose,
                              statics, kind, self.margin, exact_minima=False)
            if chk.ok:
                return Trajectory(
                    finger, kind, path, path[-1].copy(), self.margin,  # type: ignore[arg-type]
                    min(chk.min_object, chk.min_fingers), True,
                    {"solve_ms": total_ms, "solve_cpu_ms": total_cpu, "solves": solves,
                     "nlp_margin": m, "nlp_n_static": len(static), "nlp_K": K,
                     "status": status, "fcl_samples": chk.samples},
                )
            n_collide += 1
        if n_collide:
            return MoveFailure("collides",
                               f"{n_collide} IPOPT solution(s) for finger {finger} failed the fcl "
                               f"check at margin {self.margin} m (statuses {statuses})", finger)
        return MoveFailure("infeasible",
                           f"IPOPT found no clear {kind} path for finger {finger} at clearances "
                           f"{self.nlp_margins} m (statuses {statuses})", finger)

    def _approach_clear(self, state: HandState, finger: int, via: np.ndarray,
                        thK: np.ndarray, statics: list[tuple[int, np.ndarray]]) -> bool:
        """The check :func:`verify_path` makes of a place path's approach interval, on that
        interval alone: its samples are the full path's (the same arithmetic from the same
        knots) and are tested by the same rules; the first sample ``via`` is tested by the
        looser approach rules here (in a full path it is the end of a free interval), so a
        False here means every path ending ``via -> thK`` fails. The exact second check
        batches its distances, so a sample within rounding (~1e-15 m) of the threshold could
        in principle be judged differently; nothing here is that close in practice."""
        chk = verify_path(self.hand, self.shape, self.scene, finger, np.array([via, thK]),
                          np.asarray(state.pose, float), statics, "place", self.margin,
                          exact_minima=False)
        return bool(chk.ok)

    def place(self, state: HandState, finger: int, target_u: float,
              elbow: int | None = None) -> Trajectory | MoveFailure:
        """Path (K, 2) rad putting ``finger``'s tip on the body point ``x(target_u)``
        (``target_u`` rad) at the current object pose, arriving along the normal; elbow branch
        ``elbow`` (+1/-1), or both tried (the current one first) when ``None``."""
        self._check_finger(state, finger)
        if not math.isfinite(target_u):
            raise InputError("target_u", target_u, "must be finite (rad)", _SRC)
        if elbow not in (None, 1, -1):
            raise InputError("elbow", elbow, "must be +1, -1 or None", _SRC)
        pose = np.asarray(state.pose, float)
        th0 = np.asarray(state.theta[finger], float)
        branches = [elbow] if elbow is not None else [elbow_of(th0), -elbow_of(th0)]
        last: MoveFailure | None = None
        for e in branches:
            cfg = approach_configs(self.hand, self.shape, finger, pose, target_u, int(e),
                                   self.d_app)
            if cfg is None:
                last = MoveFailure("unreachable", f"finger {finger} cannot reach u = "
                                   f"{target_u:.4f} rad (or its approach point) on elbow {e}",
                                   finger)
                continue
            th_c, th_a = cfg
            res = self._run(state, finger, "place", th0, th_a, th_c)
            if isinstance(res, Trajectory):
                return res
            last = res
        return last if last is not None else MoveFailure("unreachable", "no branch", finger)

    def lift(self, state: HandState, finger: int) -> Trajectory | MoveFailure:
        """Path (K, 2) rad lifting ``finger`` off its contact along the normal and parking it
        (:meth:`park`)."""
        self._check_finger(state, finger)
        if not state.p[finger]:
            raise InputError("finger", finger, "must be in contact to be lifted", _SRC)
        pose = np.asarray(state.pose, float)
        th0 = np.asarray(state.theta[finger], float)
        u = contact_u(self.shape, self.hand, state, finger)
        cfg = approach_configs(self.hand, self.shape, finger, pose, u, elbow_of(th0), self.d_app)
        others = [k for k in range(self.hand.M) if k != finger]
        segs = (np.concatenate([self.hand.capsules(state.theta[k], k) for k in others])
                if others else np.zeros((0, 2, 2)))
        # the retreat knot: along the normal when that obeys the retreat rule, else the
        # shortest joint-space ray that does (see gaitopt.primitives.retreat)
        th_a = plan_retreat(self.hand, self.shape, finger, th0, pose,
                            target=self.d_app - self.hand.link_radius, margin=self.margin,
                            others=segs, candidates=() if cfg is None else (cfg[1],))
        if th_a is None:
            return MoveFailure("unreachable", f"finger {finger} has no retreat from u = {u:.4f} "
                               f"rad whose clearance grows monotonically to "
                               f"{self.d_app - self.hand.link_radius} m", finger)
        park = self.park(finger, (float(pose[0]), float(pose[1])))
        return self._run(state, finger, "lift", th0, th_a, park)


@FINGER_MOVE.register("ours")
def _make_ours(hand: Hand, shape: Ellipse, **options: object) -> OursFingerMove:
    return OursFingerMove(hand, shape, **options)  # type: ignore[arg-type]
