"""The run API's early-limit fall-back (gaitopt.sim.api.LIMIT_EARLY_FALLBACK_DEG).

Table II's 5.2 (a = .065, b = 1.25a, mu = 35, a cell the paper failed) has an empty viability
kernel at the plant's default 1.5 deg early limit declaration: with it the run stopped at step
1 (4.8 deg, Grasp Select found nothing viable). The run API then takes the first smaller
declaration whose kernel is not empty (0.5 deg) and the gait goes on.
"""

from __future__ import annotations

import math

from gaitopt.core.hand import default_hand
from gaitopt.core.shapes import Ellipse
from gaitopt.primitives.viability import viability_kernel
from gaitopt.sim.api import LIMIT_EARLY_DEG, RunConfig, run

A, B, MU = 0.065, 0.08125, 35.0


def test_kernel_is_empty_at_the_default_and_not_at_the_fallback():
    shape = Ellipse(A, B)
    hand = default_hand(shape)
    from gaitopt.sim.prims import make_primitives

    at = {e: make_primitives("ours", hand, shape, MU, limit_early_deg=e).kernel_viable_states(1)
          for e in (LIMIT_EARLY_DEG["kinematic"], 0.5)}
    assert at[1.5] == 0
    assert at[0.5] > 1000
    # the kernel is the same object the selector uses (cached by its arguments)
    assert viability_kernel(hand, shape, MU, 1, early=math.radians(1.5),
                            n_u=180).stats["viable"] == 0


def test_run_falls_back_and_gets_past_the_first_switches():
    rec = run(RunConfig(plant="kinematic", a=A, b=B, mu_deg=MU, rotation_deg=60.0,
                        frames=False))
    s = rec.summary()
    assert s["config"]["limit_early_used_deg"] == 0.5
    assert s["works"], (s["stop_reason"], s["primitive_failures"])
    assert s["grasp_switches"] >= 5
    # an explicit declaration is used as given: 1.5 deg stops at once, as before the fall-back
    s15 = run(RunConfig(plant="kinematic", a=A, b=B, mu_deg=MU, rotation_deg=60.0,
                        frames=False, limit_early_deg=1.5)).summary()
    assert s15["config"]["limit_early_used_deg"] == 1.5
    assert not s15["works"] and s15["net_rotation_deg"] < 10.0
