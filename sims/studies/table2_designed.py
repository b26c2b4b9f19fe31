# Study (issue 15): see sims/results/designs/README.md
"""Design each distinct Table II cell (M = 3, default or paper2012 fingers) with the closed-loop
check on; the check is the kinematic closed loop 720 deg with the design. One JSON line per cell."""
import json
import sys
import time

from gaitopt.design import design

cells = [("1.1", .06, .078, 45), ("2.1", .07, .077, 40), ("2.2", .07, .077, 35),
         ("2.3", .07, .077, 30), ("4.1", .08, .088, 45), ("5.1", .065, .08125, 45),
         ("5.2", .065, .08125, 35), ("6.1", .08, .08, 30), ("6.2", .08, .08, 25),
         ("6.3", .08, .08, 20)]
fingers = sys.argv[1]
only = sys.argv[2].split(",") if len(sys.argv) > 2 else None
M = int(sys.argv[3]) if len(sys.argv) > 3 else 3
order = only or [c[0] for c in cells]
for name, a, b, mu in sorted(cells, key=lambda c: order.index(c[0]) if c[0] in order else 99):
    if only and name not in only:
        continue
    t0 = time.process_time()
    w0 = time.perf_counter()
    d = design(a, b, mu, M, fingers=fingers)
    print(json.dumps({"cell": name, "fingers": fingers, "M": M,
                      "cpu_s": round(time.process_time() - t0, 1),
                      "wall_s": round(time.perf_counter() - w0, 1),
                      "psi_deg": [round(p, 2) for p in d.psi_deg],
                      "R_mm": [round(r * 1000, 2) for r in d.R_m], "scores": d.scores,
                      "claimed": {k: v for k, v in d.gait.items() if k != "steps_deg"},
                      "checks": d.search["closed_loop_checks"],
                      "evenly_spaced_won": d.search["evenly_spaced_won"],
                      "runner_up": d.runner_up and d.runner_up["why_lost"]}), flush=True)
