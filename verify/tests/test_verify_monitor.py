"""The runtime monitor on traces walked through hand-built strategies, with injected faults."""

from __future__ import annotations

from typing import Any

import pytest
from gaitopt_verify import handmade
from gaitopt_verify.monitor import Monitor, check_trace

from gaitopt.errors import InputError


def walk(strategy: dict[str, Any], env_seq: list[dict[str, bool]]) -> list[dict[str, Any]]:
    """States of the strategy's play against the environment moves ``env_seq`` (after init)."""
    nodes = {n["id"]: n for n in strategy["nodes"]}
    env = strategy["env"]
    cur = next(n for n in strategy["nodes"] if n["initial"])
    out = [dict(cur["state"])]
    for e in env_seq:
        full = {k: e.get(k, False) for k in env}
        (cur,) = [nodes[m] for m in cur["succ"]
                  if all(nodes[m]["state"][k] == full[k] for k in env)]
        out.append(dict(cur["state"]))
    return out


NONE: dict[str, bool] = {}
L0 = {"l0": True}


def test_clean_trace_has_no_violation_and_pending_goal():
    spec = handmade.controller_spec(3)
    trace = walk(handmade.figure3_strategy(3), [NONE, L0, L0, NONE, NONE])
    mon = check_trace(spec, trace, [0.1 * k for k in range(len(trace))])
    assert mon.first is None and mon.report()["ok"]
    live = mon.liveness()["G_free"]
    assert live["status"] == "pending" and live["last_seen"] == 5 and live["steps_since"] == 0
    # a limit that is never cleared: still only pending, with the steps since the goal held
    mon2 = check_trace(spec, walk(handmade.figure3_strategy(3), [NONE, L0]))
    assert mon2.first is None
    assert mon2.liveness()["G_free"]["steps_since"] == 1


def test_planner2_limit_right_after_a_gait_is_A5():
    """Section VI: the gait had just ended (flag) and a limit came at once -> A5, at that step."""
    spec = handmade.planner_spec(2, 3, 8)
    strat = handmade.planner_strategy(2, 3, 8)
    trace = walk(strat, [NONE, L0, L0, NONE])  # limit on finger 0, superposition, lift, clear
    assert trace[-1]["flag"] and not any(trace[-1][f"l{i}"] for i in range(3))
    times = [0.5 * k for k in range(len(trace) + 1)]
    mon = Monitor(spec)
    for s, t in zip(trace, times, strict=False):
        assert mon.step(s, t) is None
    # the environment raises l1 right after the gait; the controller did not expect it and
    # kept its torque (the paper's stagnation): A5 is the first violation, GP3 is excused
    stale = {**trace[-1], "l1": True, "flag": False}
    v = mon.step(stale, times[len(trace)])
    assert v is not None and v.clause == "A5" and v.kind == "assumption"
    assert v.step == len(trace) and v.time == times[len(trace)]
    assert [(w.clause, w.excused) for w in mon.violations] == [("A5", False), ("GP3", True)]
    assert mon.first == v


def test_guarantee_violation_named():
    spec = handmade.controller_spec(3)
    trace = walk(handmade.figure3_strategy(3), [NONE, L0])
    # lift two fingers at once: P1 (no pair in contact) breaks, assumptions hold
    trace.append({**trace[-1], "p0": False, "p1": False})
    mon = check_trace(spec, trace)
    assert mon.first is not None and mon.first.clause == "P1" and mon.first.kind == "guarantee"
    assert not mon.first.excused and mon.first.step == 3


def test_init_clauses_checked_at_step_zero():
    spec = handmade.controller_spec(3)
    mon = Monitor(spec)
    v = mon.step({"l0": True, "l1": False, "l2": False, "p0": True, "p1": False, "p2": True}, 0)
    assert v is not None and v.clause == "init_env"
    assert [w.clause for w in mon.violations] == ["init_env", "init_sys"]


def test_monitor_bad_input():
    spec = handmade.controller_spec(3)
    mon = Monitor(spec)
    with pytest.raises(InputError, match="p2"):
        mon.step({"l0": False, "l1": False, "l2": False, "p0": True, "p1": True}, 0.0)
    ok = {"l0": False, "l1": False, "l2": False, "p0": True, "p1": True, "p2": False}
    mon.step(ok, 1.0)
    with pytest.raises(InputError, match="time"):
        mon.step(ok, 0.5)
    with pytest.raises(InputError, match="time"):
        mon.step(ok, float("nan"))
    with pytest.raises(InputError, match="spec"):
        Monitor({"not": "a spec"})


def test_resume_skips_the_step_into_the_resumed_state_only():
    """After a recovery the trace goes on from a state of the controller's choosing: the step
    into it is not checked (the break was recorded already), every later step is."""
    spec = handmade.controller_spec(3)
    trace = walk(handmade.figure3_strategy(3), [NONE, NONE])
    mon = Monitor(spec)
    for k, s in enumerate(trace):
        mon.step(s, float(k))
    # a jump that would break P1 as a step (two fingers lifted at once) is not checked ...
    jump = {**trace[-1], "p0": False, "p1": False, "p2": True}
    mon.resume(jump, 3.0)
    assert mon.first is None and mon.steps == len(trace) + 1
    # ... but the next step from there is, against the resumed state
    got = mon.step({**jump, "p1": True}, 4.0)
    assert got is None
    got = mon.step({**jump, "p1": False, "p2": False, "p0": True}, 5.0)
    assert got is not None and got.clause == "P1" and got.kind == "guarantee"
    with pytest.raises(InputError):
        mon.resume({"nope": 1}, 6.0)
