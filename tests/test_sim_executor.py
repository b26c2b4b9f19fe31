"""The executor on the kinematic plant: scripted limits answered with the strategy's moves,
assumption violations, the run record, and the mapping function of Table I."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hst

from gaitopt.core import se2
from gaitopt.core.fc import is_force_closure
from gaitopt.core.hand import default_hand
from gaitopt.core.shapes import Ellipse
from gaitopt.errors import InputError
from gaitopt.primitives.common import park_configuration
from gaitopt.primitives.limits import finger_margins, rotation_until_limit
from gaitopt.primitives.manipulate import manipulate
from gaitopt.primitives.state import GraspChoice, GraspFailure, HandState, Trajectory
from gaitopt.sim.api import strategy_table
from gaitopt.sim.executor import Executor, ExecutorSettings, PrimitiveSet
from gaitopt.sim.mapping import load_mapping
from gaitopt.sim.plant import PlantConfig, hand_geometry, make_plant
from gaitopt.sim.record import RunRecord
from gaitopt.sim.setup import initial_configuration
from gaitopt.sim.strategy import StrategyTable

SHAPE = Ellipse(0.07, 0.077)
MU = 40.0


class ScriptedPrimitives(PrimitiveSet):
    """Test primitives: the real Manipulate; a Grasp Select that takes, on a 2-degree grid,
    the reachable FC target with the longest free rotation of the auxiliary finger; Finger
    Moves as straight joint paths (the kinematic plant does not collide). They keep the test
    about the executor, independent of the primitives under development."""

    name = "scripted"

    def __init__(self, hand, shape, mu_deg):  # type: ignore[no-untyped-def]
        self.hand, self.shape, self.mu = hand, shape, mu_deg

    def manipulate(self, hs, pair, direction, stop_phi, phi_dot):  # type: ignore[no-untyped-def]
        return manipulate(self.hand, self.shape, hs, pair, direction * phi_dot,
                          phi_stop=stop_phi)

    def grasp_select(self, hs, stay, aux, release, direction):  # type: ignore[no-untyped-def]
        g_op = se2.g_inv(se2.g(*hs.pose))
        _, u_stay = self.shape.closest_point(se2.transform(g_op, self.hand.fk(hs.theta[stay],
                                                                             stay)))
        us = np.radians(np.arange(0.0, 360.0, 2.0))
        best = None
        for elbow in (1, -1):
            m = finger_margins(self.hand, aux, elbow, us, hs.phi, self.shape.a, self.shape.b,
                               hs.pose[:2])
            ok = (m.total > 0.02) & np.asarray(
                is_force_closure(float(u_stay), us, self.shape, self.mu), dtype=bool)
            if not ok.any():
                continue
            rot = rotation_until_limit(self.hand, aux, elbow, us[ok], hs.phi, direction,
                                       self.shape.a, self.shape.b, hs.pose[:2])
            k = int(np.argmax(rot))
            if best is None or rot[k] > best[0]:
                best = (float(rot[k]), float(us[ok][k]), elbow, m.theta[ok][k])
        if best is None:
            return GraspFailure("none_reachable", "scripted: no target", stay, aux)
        _, u, elbow, th = best
        pt = se2.transform(se2.g(*hs.pose), self.shape.point(u))
        return GraspChoice(aux, stay, release, u, pt, elbow, th, best[0])

    def place(self, hs, choice):  # type: ignore[no-untyped-def]
        path = np.linspace(hs.theta[choice.aux], choice.theta_target, 5)
        return Trajectory(choice.aux, "place", path, choice.theta_target, 0.0, 0.0)

    def lift(self, hs, finger):  # type: ignore[no-untyped-def]
        park = park_configuration(self.hand, self.shape, finger, tuple(hs.pose[:2]))
        return Trajectory(finger, "lift", np.linspace(hs.theta[finger], park, 5), park, 0.0, 0.0)


def _executor(strategy: StrategyTable, env_override, settings: ExecutorSettings | None = None,
              monitor=None):  # type: ignore[no-untyped-def]
    hand = default_hand(SHAPE)
    theta0 = initial_configuration(hand, SHAPE, MU, [0, 1])
    plant = make_plant("kinematic")
    plant.reset(hand_geometry(hand), SHAPE, PlantConfig(mu_deg=MU), theta0, np.zeros(3))
    cfg = settings or ExecutorSettings(mu_deg=MU, max_manipulate_deg=2.0, max_steps=40,
                                       rotation_goal_deg=1e6, frames=False)
    rec = RunRecord(config={"a": SHAPE.a, "b": SHAPE.b, "mu_deg": MU})
    ex = Executor(hand, SHAPE, strategy, load_mapping(), plant,
                  ScriptedPrimitives(hand, SHAPE, MU), cfg, rec, monitor=monitor,
                  env_override=env_override)
    return ex, rec


def _scripted_env(script: dict[int, list[int]]):  # type: ignore[no-untyped-def]
    """An environment that adds limits on the listed fingers at the first step >= the listed
    one where the hand is in free manipulation (no limit now or in the current node, two
    fingers on, the listed ones among them), so the injection respects A4; everything else is
    measured. ``env.injected`` logs ``(step, fingers)``."""
    pending = sorted(script.items())
    injected: list[tuple[int, list[int]]] = []
    last = [False]  # whether the previous environment (the current node's l's) had a limit

    def env(step, measured, st):  # type: ignore[no-untyped-def]
        out = dict(measured)
        free = not any(measured.values()) and not last[0] and int(np.sum(st.p)) == 2
        if pending and step >= pending[0][0] and free and all(st.p[i] for i in pending[0][1]):
            _, fingers = pending.pop(0)
            for i in fingers:
                out[f"l{i}"] = True
            injected.append((step, fingers))
        last[0] = any(out.values())
        return out

    env.injected = injected  # type: ignore[attr-defined]
    return env


@pytest.mark.parametrize("script", [
    {3: [0]},                    # finger 0 limited in free manipulation
    {2: [1], 9: [2]},            # two separate gaits
    {4: [0, 1]},                 # both grasping fingers at once: finger rewind
])
def test_executor_answers_each_scripted_limit_with_the_strategys_move(script):
    strat = strategy_table("gait_controller", M=3)
    env = _scripted_env(script)
    ex, rec = _executor(strat, env)
    ex.run()
    assert rec.error is None, rec.error
    assert not rec.primitive_failures, rec.primitive_failures
    assert not rec.assumption_violations, rec.assumption_violations
    steps = rec.steps
    assert len(steps) >= 12
    for a, b in itertools.pairwise(steps):
        # the node taken is the strategy's successor for the environment measured after a
        succ = strat.successors(a.node, a.env_measured)
        assert b.node in succ
        # and the plant's contacts after b's contact phase are the node's p's
        want = [bool(strat.state(b.node)[f"p{i}"]) for i in range(3)]
        assert b.p_measured == want, (b.step, b.p_measured, want)
    # every injected limit was answered with the gait of Figure 3: the auxiliary finger
    # placed (all three on), then the limited finger lifted
    assert [f for _, f in env.injected] == [f for _, f in sorted(script.items())]
    for k, fingers in env.injected:
        # env of step k is measured at the end of step k - 1 and drives the move into step k
        at = next(s for s in steps if s.step == k - 1)
        assert all(at.env_measured[f"l{i}"] for i in fingers)
        later = [s for s in steps if s.step >= k]
        assert any(all(s.p_measured) for s in later[:3]), "auxiliary finger not placed"
        for i in fingers:
            assert any(not s.p_measured[i] for s in later), f"finger {i} never lifted"
    assert rec.grasp_switches >= sum(len(v) for v in script.values())


def test_scripted_limits_on_figure3_handmade_strategy():
    """The hand-built Figure 3 strategy of the verification harness (independent of the
    synthesizer) is run the same way."""
    from gaitopt_verify.handmade import figure3_strategy

    strat = StrategyTable(figure3_strategy(3), "figure3")
    ex, rec = _executor(strat, _scripted_env({2: [1], 8: [0]}))
    ex.run()
    assert rec.error is None and not rec.primitive_failures
    for a, b in itertools.pairwise(rec.steps):
        assert b.node in strat.successors(a.node, a.env_measured)
    assert rec.grasp_switches >= 2


def test_assumption_violation_is_recorded_and_the_run_stops_cleanly():
    """A limit on a finger that is off the object breaks A2: no successor, the monitor names
    the clause, the record comes back with it (no exception)."""
    from gaitopt_verify.monitor import Monitor

    from gaitopt.spec import load

    strat = strategy_table("gait_controller", M=3)

    def env(step, measured, st):  # type: ignore[no-untyped-def]
        out = dict(measured)
        if step == 3:
            out["l2"] = True  # finger 2 is parked, off the object
        return out

    ex, rec = _executor(strat, env, monitor=Monitor(load("gait_controller", {"M": 3})))
    ex.run()
    assert rec.stop_reason == "assumption violation"
    assert [v["clause"] for v in rec.assumption_violations] == ["A2"]
    assert rec.assumption_violations[0]["step"] == 2
    assert not rec.works
    assert len(rec.steps) == 3


def test_controller_reaches_its_rotation_on_the_kinematic_plant_with_real_limits():
    strat = strategy_table("gait_controller", M=3)
    cfg = ExecutorSettings(mu_deg=MU, rotation_goal_deg=40.0, max_steps=200, frames=True)
    ex, rec = _executor(strat, None, cfg)
    ex.run()
    s = rec.summary()
    assert s["error"] is None and not s["primitive_failures"], s
    assert s["works"] and s["net_rotation_deg"] >= 40.0 - 1e-6
    assert s["grasp_switches"] >= 1
    assert s["max_slip_m"] < 1e-9  # the kinematic plant follows eq. (4) exactly
    json.dumps(rec.to_dict())  # the record is JSON-safe
    labels = [f.label for f in rec.frames]
    assert labels[0] == "start" and labels[-1] == "final configuration"
    assert "end of Manipulate" in labels


def test_record_is_written_incrementally(tmp_path):
    strat = strategy_table("gait_controller", M=3)
    ex, rec = _executor(strat, _scripted_env({2: [0]}))
    rec.jsonl_path = str(tmp_path / "run.jsonl")
    ex.run()
    lines = [json.loads(x) for x in (tmp_path / "run.jsonl").read_text().splitlines()]
    assert [x["type"] for x in lines] == ["step"] * len(rec.steps) + ["summary"]
    assert lines[-1]["grasp_switches"] == rec.grasp_switches


# ---------------------------------------------------------------------------- mapping


def _table1(state: dict, M: int = 3) -> str | None:
    """Table I read literally (M = 3), with the planners' no-torque holds."""
    on = [state[f"p{i}"] for i in range(M)]
    l_some = any(state[f"l{i}"] for i in range(M))
    torque = state.get("tau_r", True) or state.get("tau_l", False)
    if sum(on) == 2 and not l_some:
        return "manipulate" if torque else "hold"
    if sum(on) == 2 and l_some:
        return "grasp_select"
    if sum(on) == 3 and l_some:
        return "finger_move"
    if sum(on) == 3:
        return "hold"
    return None


@settings(max_examples=200)
@given(hst.lists(hst.booleans(), min_size=6, max_size=6), hst.booleans(), hst.booleans(),
       hst.booleans())
def test_mapping_matches_table1_on_every_valuation(bits, planner, tau_r, tau_l):
    state = {f"l{i}": bits[i] for i in range(3)} | {f"p{i}": bits[3 + i] for i in range(3)}
    if planner:
        state |= {"tau_r": tau_r, "tau_l": tau_l}
    rule = load_mapping().rule_for(state, 3)
    assert (None if rule is None else rule.primitive) == _table1(state)


@pytest.mark.parametrize("name", ["gait_controller", "gait_planner_1", "gait_planner_2"])
def test_every_synthesized_node_is_mapped(name):
    strat = strategy_table(name, M=3, N=8)
    load_mapping().check_strategy({"nodes": list(strat.nodes.values())}, 3, name)


def test_bad_mapping_file_names_the_key(tmp_path):
    good = json.loads(load_mapping.__globals__["resources"].files("gaitopt.sim")
                      .joinpath("mapping.json").read_text())
    bad = json.loads(json.dumps(good))
    bad["rules"][2]["primitive"] = "teleport"
    f = tmp_path / "m.json"
    f.write_text(json.dumps(bad))
    with pytest.raises(InputError, match=r"rules\[2\]\.primitive.*teleport"):
        load_mapping(f)
    bad = json.loads(json.dumps(good))
    bad["rules"][0]["when"]["fingers"] = 2
    f.write_text(json.dumps(bad))
    with pytest.raises(InputError, match=r"rules\[0\]\.when\.fingers"):
        load_mapping(f)
    f.write_text("{not json")
    with pytest.raises(InputError, match=r"m\.json"):
        load_mapping(f)


def test_unmapped_strategy_node_is_rejected_before_running():
    strat = strategy_table("gait_controller", M=3)
    data = {"spec": "x", "env": strat.env, "sys": strat.sys,
            "nodes": [{"id": 0, "state": {"l0": False, "l1": False, "l2": False, "p0": True,
                                          "p1": False, "p2": False},
                       "initial": True, "succ": [0]}]}
    with pytest.raises(InputError, match=r"nodes\[id=0\]"):
        load_mapping().check_strategy(data, 3, "handmade")


def test_sector_measurement_is_centred_on_the_start():
    strat = strategy_table("gait_planner_1", M=3, N=8)
    ex, _ = _executor(strat, None)
    w = 2 * math.pi / 8
    assert ex.sector(0.0) == 0
    assert ex.sector(-0.49 * w) == 0 and ex.sector(0.49 * w) == 0
    assert ex.sector(0.51 * w) == 1 and ex.sector(-0.51 * w) == 7
    assert ex.sector(3.2 * w) == 3


def test_hand_state_puts_a_touching_tip_on_the_boundary():
    strat = strategy_table("gait_controller", M=3)
    ex, _ = _executor(strat, None)
    st = ex.plant.state()
    # push finger 0's tip 5 micrometres into the object, as a contact solver would
    hand = ex.hand
    tip = hand.fk(st.theta[0], 0)
    n_in = -tip / np.linalg.norm(tip)
    th = hand.ik(tip + 5e-6 * n_in, 0, 1 if st.theta[0][1] >= 0 else -1)
    st.theta[0] = th
    hs: HandState = ex.hand_state(st)
    fixed = hand.fk(hs.theta[0], 0)
    assert abs(float(SHAPE.signed_distance(fixed))) < 1e-10
    assert np.linalg.norm(fixed - tip) < 1e-5


# ---------------------------------------------------------------------------- planners


def test_gait_planner_1_goes_from_t0_to_t3():
    """N = 32 sectors (11.25 deg), the goal at the paper's t3 angle (GOAL = 3N/8 = 12). A
    grasp here turns the object 6-15 deg, so a limit sometimes comes right after a gait
    (A5 broken); with ``on_violation="resync"`` each is recorded and the run goes on."""
    strat = strategy_table("gait_planner_1", M=3, N=32)
    assert strat.params["GOAL"] == 12
    cfg = ExecutorSettings(mu_deg=MU, max_steps=400, N=32, frames=False, on_violation="resync")
    ex, rec = _executor(strat, None, cfg)
    ex.run()
    s = rec.summary()
    assert s["error"] is None and not s["primitive_failures"], s
    assert s["stop_reason"] == "goal t12 reached"
    assert s["visited_sectors"] == list(range(13))
    assert s["t_mismatches"] == 0
    assert abs(s["net_rotation_deg"] - 135.0) < 11.25 / 2
    assert s["resyncs"] == len(s["assumption_violations"])
    assert {v["clause"] for v in s["assumption_violations"]} <= {"A5"}
    assert not s["works"] or not s["assumption_violations"]


def test_gait_planner_2_heads_for_t3_and_never_enters_t4():
    """N = 32: the paper's t1, t3, t4 angles are sectors 4, 12, 16."""
    strat = strategy_table("gait_planner_2", M=3, N=32)
    assert (strat.params["T_A"], strat.params["T_B"], strat.params["T_BAN"]) == (4, 12, 16)
    cfg = ExecutorSettings(mu_deg=MU, max_steps=250, N=32, alternations=1, frames=False,
                           on_violation="resync")
    ex, rec = _executor(strat, None, cfg)
    ex.run()
    s = rec.summary()
    assert s["error"] is None and not s["primitive_failures"], s
    assert 16 not in s["visited_sectors"] and 12 in s["visited_sectors"]
    assert max(st.phi_deg for st in rec.steps) < 180.0 - 11.25 / 2
    # after t3 the torque is reversed: the measured sector goes down again
    seq = [st.t_measured for st in rec.steps if st.t_measured is not None]
    k = seq.index(12)
    assert min(seq[k:]) < 12


def test_gait_planner_2_limit_right_after_a_gait_is_an_A5_violation():
    """The paper's Planner 2 failure: at N = 8 a sector (45 deg) is longer than a grasp's
    free rotation here, so a limit comes right after a gait. The executor stops with the
    monitor's A5 and returns the record."""
    from gaitopt_verify.monitor import Monitor

    from gaitopt.spec import load

    strat = strategy_table("gait_planner_2", M=3, N=8)
    cfg = ExecutorSettings(mu_deg=MU, max_steps=200, N=8, frames=False)
    ex, rec = _executor(strat, None, cfg,
                        monitor=Monitor(load("gait_planner_2", dict(strat.params))))
    ex.run()
    assert rec.stop_reason == "assumption violation"
    assert [v["clause"] for v in rec.assumption_violations][:1] == ["A5"]
    assert not rec.works


def test_limits_are_measured_on_contact_corrected_angles():
    # a simulated tip pressed 0.15 mm into the object (contact-solver penetration) puts the
    # link points just behind it inside the object: COLLISION_DETECT on the raw angles fires
    # although the finger is nowhere near a link collision; the executor measures l_i on the
    # angles with the tip put back on the boundary (what the primitives plan from)
    from gaitopt.sim.executor import _Run

    strat = strategy_table("gait_controller", M=3)
    ex, _ = _executor(strat, None)
    st = ex.plant.state()
    hand = ex.hand
    run_ = _Run(node=0, pair=(0, 1), latched=np.zeros(3, dtype=bool))
    assert not np.any(ex.limits(st, run_))
    fired = []
    for i in (0, 1):
        tip = hand.fk(st.theta[i], i)
        _, u = SHAPE.closest_point(tip)
        pressed = hand.ik(tip + 1.5e-4 * SHAPE.normal(float(u)), i,
                          1 if st.theta[i][1] >= 0 else -1)
        s2 = st.copy()
        s2.theta[i] = pressed
        if not hand.collision_detect(pressed, i, SHAPE, s2.pose, tol=1e-6):
            continue
        fired.append(i)
        run_ = _Run(node=0, pair=(0, 1), latched=np.zeros(3, dtype=bool))
        assert not ex.limits(s2, run_)[i]
    assert fired  # the raw test fires for at least one finger: the case is exercised
