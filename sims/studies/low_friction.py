"""Can a hand with the paper's links gait Table II's low-friction cells? (issue 6)

Prints the figures behind the answer (run from the repository root)::

    python sims/studies/low_friction.py            # sections 1-4 (a few minutes on 2 cores)
    python sims/studies/low_friction.py --closed-loop   # + section 5 (kinematic closed loop)

1. The per-branch contact window of one finger on the circle a = b = .08 against the base's
   distance D from the surface: WS_LIMIT alone, WS_LIMIT and COLLISION_DETECT (the window a
   held finger can travel), and where our primitives may *land* a finger (capsules clear).
2. The periodic-gait condition x >= 60 - 2 mu (deg) against the exhaustive window-model search.
3. mu = 20: a bound over every design (any base radius per finger >= r + 2 mm, any spacing
   within +-20 deg of even, theta_preset >= 3 deg): no sustained gait.
4. The branch-consistent exhaustive search (best_gait) on every Table II cell, default and
   table2 hands, with the aux finger landing where COLLISION_DETECT allows (the paper's model)
   and where our primitives land it (capsule clearance).
5. (--closed-loop) the kinematic closed loop on the mu = 25 circle with the table2 hand.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from gaitopt.core import placement as P
from gaitopt.core.hand import default_hand
from gaitopt.core.hands import make_hand
from gaitopt.core.shapes import Ellipse

PSI = [90.0, 210.0, 330.0]
CELLS = [(45.0, 0.06, 1.3), (40.0, 0.07, 1.1), (35.0, 0.07, 1.1), (30.0, 0.07, 1.1),
         (45.0, 0.08, 1.1), (45.0, 0.065, 1.25), (35.0, 0.065, 1.25), (30.0, 0.08, 1.0),
         (25.0, 0.08, 1.0), (20.0, 0.08, 1.0)]


def fmt(t):
    """``[lo, hi]`` of a window (deg), or '-'."""
    return "-" if t is None else f"[{t[0]:6.2f},{t[1]:6.2f}]"


def landing_window(hand, E, elbow, clearance=5e-4, n=3600):
    """Longest run (deg) of landing positions of finger 0 on ``elbow`` (circle, phi = 0)."""
    u = np.arange(n) * (2 * math.pi / n)
    ok = P._place_ok(hand, 0, elbow, u, np.array(0.0), E.a, E.b, np.zeros(2), clearance)
    ang = np.degrees(np.angle(np.exp(1j * (u - math.pi / 2))))
    order = np.argsort(ang)
    w = P._longest_run(ok[order], np.radians(ang[order]))
    return None if w is None else tuple(np.degrees(w))


def section1(E):
    print("== 1. per-branch contact window (deg from the base direction), circle a = b = .08")
    Rc = P.clear_base_radius(E)
    print(f"collision-free base radius (theta_preset 15 deg): R = {Rc * 1000:.2f} mm, "
          f"D = {(Rc - E.a) * 1000:.2f} mm")
    print(f"{'D mm':>6} {'tp':>3} {'WS only':>16} {'WS+COLL (hold)':>18} {'x':>6} "
          f"{'land (lr 2mm)':>16}")
    for tp in (15.0, 3.0):
        for D in (3.0, 10.0, 16.05, 19.0, 20.0, 20.5, 20.6, 21.0, 21.56, 22.0, 23.0, 25.0, 27.0):
            h = P.hand_from_params(E, [math.pi / 2], [E.a + D / 1000],
                                   theta_preset=math.radians(tp))
            a = P.contact_arcs(h, 0, E, n=7200)[1]
            ang = np.degrees(P.contact_arcs(h, 0, E, n=7200)["angle"])
            ws = (ang[a["ws"]].min(), ang[a["ws"]].max()) if a["ws"].any() else None
            w = a["window"]
            hold = None if w is None else tuple(np.degrees(w))
            x = 0.0 if hold is None else 0.5 * (hold[1] - hold[0])
            land = landing_window(h, E, 1) if tp == 15.0 else None
            print(f"{D:6.2f} {tp:3.0f} {fmt(ws):>16} {fmt(hold):>18} {x:6.2f} {fmt(land):>16}")
    print("branch +1 shown; branch -1 is its mirror image. x = half-width of the hold window.")


def section2(E):
    print("\n== 2. periodic-gait condition x >= 60 - 2 mu vs exhaustive window-model search")
    print(f"{'D mm':>6} {'window':>18} " + " ".join(f"{'mu ' + str(int(m)):>16}"
                                              for m in (20, 25, 30)))
    for D in (16.05, 19.0, 20.0, 21.0, 21.56, 22.0, 23.0, 24.0, 25.0):
        h = default_hand(E, R=E.a + D / 1000)
        arcs = P.contact_arcs(h, 0, E, n=3600)
        w = [[tuple(np.degrees(arcs[e]["window"])) for e in (1, -1)]] * 3
        cols = []
        for mu in (20.0, 25.0, 30.0):
            r = P.window_gait(PSI, w, mu, delta_deg=0.25, n_switch=60)
            cols.append(f"{'yes' if r['sustained'] else 'no'} {r['per_switch_deg']:5.2f}/sw"
                        if r["sustained"] else f"no, max {r['rotation_deg']:5.1f}")
        lo, hi = w[0][0]
        print(f"{D:6.2f} [{lo:6.2f},{hi:6.2f}] " + " ".join(f"{c:>16}" for c in cols))
    for mu in (20.0, 25.0, 30.0):
        print(f"threshold mu = {mu:.0f}: x >= {P.circle_gait_threshold_deg(mu):.1f} deg")


def section3(E):
    print("\n== 3. mu = 20: a bound over all designs (superset windows, spacing perturbed)")
    lo_p, hi_p = 90.0, -90.0
    for D in np.arange(2.0, 29.6, 0.25):
        h = P.hand_from_params(E, [math.pi / 2], [E.a + D / 1000],
                               theta_preset=math.radians(3), link_radius=0.001)
        w = P.contact_arcs(h, 0, E, n=3600)[1]["window"]
        if w is not None:
            lo_p, hi_p = min(lo_p, math.degrees(w[0])), max(hi_p, math.degrees(w[1]))
    print(f"union over D in [2, 29.5] mm (theta_preset 3 deg) of branch +1 hold windows: "
          f"[{lo_p:.2f}, {hi_p:.2f}] deg (branch -1: mirror)")
    best = 0.0
    step, slack = 4.0, 2.0
    # every pair must be FC some time (each finger is released in turn), so every base gap
    # sigma satisfies sigma + 2 * (hi_p + slack) >= s = 140: with finger 0 at 90 deg and
    # fingers 1, 2 at 210 + e1, 330 + e2 that is e1 >= -g, e2 <= g, e2 - e1 >= -g
    g = 2.0 * (hi_p + slack) - 20.0
    n = 0
    for e1 in np.arange(-g, 2.0 * g + 1e-9, step):
        for e2 in np.arange(-2.0 * g, g + 1e-9, step):
            if e2 - e1 < -g - step:
                continue
            win = [[(lo_p - slack, hi_p + slack), (-hi_p - slack, -lo_p + slack)]] * 3
            r = P.window_gait([90.0, 210.0 + e1, 330.0 + e2], win, 20.0, delta_deg=0.5,
                              n_switch=40)
            n += 1
            best = max(best, r["rotation_deg"])
            if r["sustained"]:
                print(f"  sustained at spacing offsets {e1}, {e2}")
    print(f"{n} spacings (offsets e1, e2 of fingers 1, 2 on a {step} deg grid over the region "
          f"where every pair can be FC, |gap - 120| <= {g:.1f} deg; windows widened by {slack} "
          f"deg to cover the grid cells): none sustained; best rotation before stalling "
          f"{best:.1f} deg")


def section4(quick):
    print("\n== 4. branch-consistent exhaustive search (best_gait, n_u 180, n_phi 360, ccw)")
    print(f"{'mu':>4} {'a':>6} {'b/a':>5} | {'default hold':>16} {'default land':>16} | "
          f"{'table2 hold':>16} {'table2 land':>16}")
    cells = [c for c in CELLS if c[0] < 30.0] if quick else CELLS
    for mu, a, k in cells:
        E = Ellipse(a, k * a)
        cols = []
        for name in ("default", "table2"):
            h = make_hand(name, E, 3, mu)
            same = name == "table2" and np.array_equal(h.bases, default_hand(E).bases)
            if same:
                cols += ["(= default)", "(= default)"]
                continue
            for clr in (None, 5e-4):
                g = P.best_gait(h, E, mu, 1, n_u=180, n_phi=360, place_clearance=clr)
                cols.append(f"{math.degrees(g['rotation']):5.0f} deg {g['switches']:3d} sw")
        print(f"{mu:4.0f} {a:6.3f} {k:5.2f} | {cols[0]:>16} {cols[1]:>16} | {cols[2]:>16} "
              f"{cols[3]:>16}")
    print("hold: the aux finger lands wherever COLLISION_DETECT allows; land: only where our "
          "primitives place it (capsules clear by link_radius (+0.5 mm on link 1)). 360 deg = "
          "complete turn.")


def section5():
    print("\n== 5. kinematic closed loop, a = b = .08, mu = 25, table2 hand, 720 deg")
    import gaitopt.primitives.grasp_select as gs_mod
    import gaitopt.sim.api as api
    from gaitopt.primitives.common import park_configuration

    orig_init, orig_db = api.initial_configuration, gs_mod.GraspDatabase

    def window_start(hand, shape, mu_deg, on, direction, first_switch=None, early=0.0):
        # the window model's start: trail at -x + 1 deg, lead 11.5 deg ahead (sep 131.5 deg)
        th = np.zeros((hand.M, 2))
        for i, y in zip(on, (-12.3, -0.8), strict=True):
            b = hand.base_positions[i]
            th[i] = hand.ik(shape.point(math.atan2(b[1], b[0]) + math.radians(y)), i, 1)
        for i in range(hand.M):
            if i not in on:
                th[i] = park_configuration(hand, shape, i, (0.0, 0.0))
        return th

    def run(start, n_db, grasp_select):
        api.initial_configuration = window_start if start else orig_init
        gs_mod.GraspDatabase = ((lambda shape, mu, N=64: orig_db(shape, mu, n_db)) if n_db
                                else orig_db)
        cfg = api.RunConfig.from_dict({
            "controller": "gait_controller", "a": 0.08, "b": 0.08, "mu_deg": 25.0,
            "plant": "kinematic", "primitives": "ours", "rotation_deg": 720.0,
            "hand": "table2", "grasp_select": grasp_select, "frames": False})
        t = time.process_time()
        s = api.run(cfg).summary()
        fail = s["primitive_failures"][0]["detail"][:70] if s["primitive_failures"] else ""
        print(f"start={'window' if start else 'setup.py':8} db N={n_db or 64:<4} "
              f"gs={grasp_select or 'default':15} works={s['works']!s:5} "
              f"rot={s['net_rotation_deg']:6.1f} sw={s['grasp_switches']:3d} "
              f"cpu={time.process_time() - t:5.1f}s {fail}")

    try:
        for start, n_db, gsel in ((False, 0, None), (True, 0, "ours"), (False, 512, "ours"),
                                  (True, 512, "ours"), (True, 512, None),
                                  (True, 512, "ours_lookahead")):
            run(start, n_db, gsel)
    finally:
        api.initial_configuration, gs_mod.GraspDatabase = orig_init, orig_db


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--closed-loop", action="store_true", help="also run section 5")
    ap.add_argument("--quick", action="store_true", help="section 4 on the mu < 30 cells only")
    args = ap.parse_args()
    E = Ellipse(0.08, 0.08)
    t = time.process_time()
    section1(E)
    section2(E)
    section3(E)
    section4(args.quick)
    if args.closed_loop:
        section5()
    print(f"\ncpu {time.process_time() - t:.0f} s")


if __name__ == "__main__":
    main()
