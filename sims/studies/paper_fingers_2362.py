# Study (issue 15): see sims/results/designs/README.md
"""Issue 21: the paper's fingers (paper2012 WS_LIMIT: theta_preset 3 deg, no fold-back limit),
evenly spaced, on Table II 2.3 and 6.2 at radii near the table2 designs: kernel counts and the
kinematic closed loop (ours, 720 deg) with that hand."""
import json
import math

from gaitopt.core.hand import base_radius_window, default_hand
from gaitopt.core.placement import clear_base_radius
from gaitopt.core.shapes import Ellipse
from gaitopt.sim.api import RunConfig, run

cases = []
sh23 = Ellipse(0.07, 0.077)
for R in (0.0965, 0.097, 0.0975):
    cases.append(("2.3", 0.07, 0.077, 30.0, R))
sh62 = Ellipse(0.08, 0.08)
Rc = clear_base_radius(sh62)
for R in (Rc + 0.0005, Rc + 0.001, Rc + 0.0015):
    cases.append(("6.2", 0.08, 0.08, 25.0, R))
for name, a, b, mu, R in cases:
    sh = Ellipse(a, b)
    lo, hi = base_radius_window(sh)
    if not lo <= R <= hi:
        print(json.dumps({"cell": name, "R_mm": R * 1000, "outside_window": [lo, hi]}), flush=True)
        continue
    h = default_hand(sh, R=R, theta_preset=math.radians(3.0), theta2_max=math.pi)
    s = run(RunConfig(plant="kinematic", a=a, b=b, mu_deg=mu, rotation_deg=720, frames=False,
                      hand="paper2012"), hand=h).summary()
    print(json.dumps({"cell": name, "R_mm": round(R * 1000, 2),
                      "window_mm": [round(lo * 1000, 2), round(hi * 1000, 2)],
                      "works": s["works"], "net": round(s["net_rotation_deg"], 1),
                      "switches": s["grasp_switches"], "stop": s["stop_reason"],
                      "early": s["config"]["limit_early_used_deg"],
                      "fail": s["primitive_failures"][:1]}), flush=True)
