"""The executor on the kinematic plant: scripted limits answered with the strategy's moves,
assumption violations, the run record, and the mapping function of Table I."""

from __future__ import annotations

import itertools
import json
import math
import re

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

    def __init__(self, hand, shape, mu_deg, honour=True,  # type: ignore[no-untyped-def]
                 worst=False):
        self.hand, self.shape, self.mu = hand, shape, mu_deg
        #: an adversarial Grasp Select: the target with the *shortest* free rotation
        self.worst = worst
        #: whether ``min_rotation`` is honoured (the paper's Grasp Select knows no such thing)
        self.honour = honour
        #: every ``min_rotation`` the executor asked for (rad or None)
        self.requests: list[float | None] = []

    def manipulate(self, hs, pair, direction, stop_phi, phi_dot):  # type: ignore[no-untyped-def]
        return manipulate(self.hand, self.shape, hs, pair, direction * phi_dot,
                          phi_stop=stop_phi)

    def grasp_select(self, hs, stay, aux, release, direction,  # type: ignore[no-untyped-def]
                     min_rotation=None):
        """The best grid target; with ``min_rotation`` (and ``honour``) a target whose own
        room is shorter is refused (``short_rotation``)."""
        self.requests.append(min_rotation)
        got = self._best(hs, stay, aux, release, direction)
        if (self.honour and min_rotation is not None and isinstance(got, GraspChoice)
                and got.predicted_rotation < min_rotation):
            return GraspFailure("short_rotation", f"best {got.predicted_rotation:.4f} rad < "
                                f"{min_rotation:.4f} rad", stay, aux)
        return got

    def _best(self, hs, stay, aux, release, direction):  # type: ignore[no-untyped-def]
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
            if self.worst:
                k = int(np.argmin(np.where(rot > 0, rot, np.inf)))
                if best is None or rot[k] < best[0]:
                    best = (float(rot[k]), float(us[ok][k]), elbow, m.theta[ok][k])
                continue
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
              monitor=None, honour=True, worst=False):  # type: ignore[no-untyped-def]
    hand = default_hand(SHAPE)
    theta0 = initial_configuration(hand, SHAPE, MU, [0, 1])
    plant = make_plant("kinematic")
    plant.reset(hand_geometry(hand), SHAPE, PlantConfig(mu_deg=MU), theta0, np.zeros(3))
    cfg = settings or ExecutorSettings(mu_deg=MU, max_manipulate_deg=2.0, max_steps=40,
                                       rotation_goal_deg=1e6, frames=False)
    rec = RunRecord(config={"a": SHAPE.a, "b": SHAPE.b, "mu_deg": MU})
    ex = Executor(hand, SHAPE, strategy, load_mapping(), plant,
                  ScriptedPrimitives(hand, SHAPE, MU, honour, worst), cfg, rec, monitor=monitor,
                  env_override=env_override)
    if hasattr(env_override, "executor"):
        env_override.executor = ex
    return ex, rec


def _spec_monitor(strategy: StrategyTable):  # type: ignore[no-untyped-def]
    """The verification harness's monitor of the strategy's spec (an independent checker)."""
    from gaitopt_verify.monitor import Monitor

    from gaitopt.spec import load

    return Monitor(load(strategy.spec, dict(strategy.params)))


def _scripted_env(script: dict[int, list[int]]):  # type: ignore[no-untyped-def]
    """An environment that adds limits on the listed fingers at the first step >= the listed
    one where the hand is in free manipulation (no limit now or in the current node, two
    fingers on, the listed ones among them), so the injection respects A4; in a planner also
    only after a step without torque and without the flag (a limit after a torque step that
    crossed a sector boundary would contradict GP2's unchanged t; after the flag it would
    break A5); everything else is measured. ``env.injected`` logs ``(step, fingers)``;
    ``env.executor`` is set by :func:`_executor` (the current node is read from it)."""
    pending = sorted(script.items())
    injected: list[tuple[int, list[int]]] = []
    last = [False]  # whether the previous environment (the current node's l's) had a limit

    def env(step, measured, st):  # type: ignore[no-untyped-def]
        out = dict(measured)
        ex = env.executor  # type: ignore[attr-defined]
        node = ex.strat.state(ex.node) if ex.node is not None else {}
        quiet = not (node.get("tau_r") or node.get("tau_l") or node.get("flag"))
        free = (not any(measured.values()) and not last[0] and int(np.sum(st.p)) == 2
                and quiet)
        if pending and step >= pending[0][0] and free and all(st.p[i] for i in pending[0][1]):
            _, fingers = pending.pop(0)
            for i in fingers:
                out[f"l{i}"] = True
            injected.append((step, fingers))
        last[0] = any(out.values())
        return out

    env.injected = injected  # type: ignore[attr-defined]
    env.executor = None  # type: ignore[attr-defined]
    return env


def _limit_onsets(rec: RunRecord, M: int) -> list[tuple[int, list[int]]]:
    """Every limit the run met, scripted or measured: ``(k, fingers)`` where the environment
    measured at the end of step ``k - 1`` has limits on ``fingers`` and step ``k - 1``'s node
    had none (the start of a gait)."""
    out = []
    for s in rec.steps:
        lim = [i for i in range(M) if s.env_measured.get(f"l{i}")]
        if lim and not any(s.state[f"l{i}"] for i in range(M)):
            out.append((s.step + 1, lim))
    return out


def _check_answers(strat: StrategyTable, rec: RunRecord, onsets) -> int:  # type: ignore[no-untyped-def]
    """Every step took the strategy's move, and every limit in ``onsets`` was answered by the
    gait of Figure 3 before any torque: the auxiliary finger placed (all fingers on), then
    each limited finger lifted, all within the gait (the steps until the strategy's node has
    no limit again), with no Manipulate while a limit is present (GP3, Table I). A gait cut
    off by the end of the run is skipped; returns how many gaits were checked."""
    steps = rec.steps
    M = strat.M
    for a, b in itertools.pairwise(steps):
        # the node taken is the strategy's successor for the environment measured after a
        assert b.node in strat.successors(a.node, a.env_measured), (a.step, b.step)
        # and the plant's contacts after b's contact phase are the node's p's
        want = [bool(strat.state(b.node)[f"p{i}"]) for i in range(M)]
        assert b.p_measured == want, (b.step, b.p_measured, want)
    checked = 0
    for k, fingers in onsets:
        # env of step k is measured at the end of step k - 1 and drives the move into step k
        at = next(s for s in steps if s.step == k - 1)
        assert all(at.env_measured[f"l{i}"] for i in fingers)
        gait, done = [], False
        for s in steps:
            if s.step < k:
                continue
            if not any(s.state[f"l{i}"] for i in range(M)):
                done = True
                break
            gait.append(s)
        if not done:
            continue  # the run ended inside this gait
        assert gait, f"no gait after the limit at step {k}"
        assert all(s.primitive != "manipulate" for s in gait), "torque while limited"
        placed = [n for n, s in enumerate(gait) if all(s.p_measured)]
        assert placed, f"auxiliary finger not placed after the limit at step {k}"
        for i in fingers:
            lifted = [n for n, s in enumerate(gait) if not s.p_measured[i]]
            assert lifted and lifted[0] > placed[0], f"finger {i} not lifted after the placement"
        checked += 1
    return checked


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
    assert len(rec.steps) >= 12
    assert [f for _, f in env.injected] == [f for _, f in sorted(script.items())]
    onsets = _limit_onsets(rec, 3)
    assert {k for k, _ in env.injected} <= {k for k, _ in onsets}
    assert _check_answers(strat, rec, env.injected) == len(env.injected)
    _check_answers(strat, rec, onsets)
    assert rec.grasp_switches >= sum(len(v) for v in script.values())


@pytest.mark.parametrize("name", ["gait_planner_1", "gait_planner_2"])
@pytest.mark.parametrize("script", [{2: [0]}, {2: [1], 12: [0]}, {3: [0, 1]}])
def test_planners_answer_each_scripted_limit_with_the_strategys_move(name, script):
    """The planners under limits the scripted environment injects between torque steps: each
    answered with the strategy's gait, the A5 contract kept (no assumption broken, checked
    by the harness's monitor), the sector never mispredicted."""
    strat = strategy_table(name, M=3, N=64)
    env = _scripted_env(script)
    cfg = ExecutorSettings(mu_deg=MU, max_steps=45, N=64, frames=False)
    ex, rec = _executor(strat, env, cfg, monitor=_spec_monitor(strat))
    ex.run()
    s = rec.summary()
    assert s["error"] is None and not s["primitive_failures"], s
    assert not s["assumption_violations"] and not s["guarantee_violations"], s
    assert s["t_mismatches"] == 0 and not s["contract_misses"]
    assert [f for _, f in env.injected] == [f for _, f in sorted(script.items())]
    onsets = _limit_onsets(rec, 3)
    assert {k for k, _ in env.injected} <= {k for k, _ in onsets}
    # every injected limit, and every measured one, answered with the strategy's gait
    assert _check_answers(strat, rec, env.injected) == len(env.injected)
    _check_answers(strat, rec, onsets)
    # the torque came back after every gait, and the sector kept moving
    assert max(st.t_measured for st in rec.steps if st.t_measured is not None) >= 3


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


def _planner_run(name: str, N: int, honour: bool = True, worst: bool = False,  # type: ignore[no-untyped-def]
                 **kw):
    strat = strategy_table(name, M=3, N=N)
    cfg = ExecutorSettings(mu_deg=MU, N=N, frames=False, **kw)
    ex, rec = _executor(strat, None, cfg, monitor=_spec_monitor(strat), honour=honour,
                        worst=worst)
    ex.run()
    return strat, ex, rec


def _check_clean_planner_run(strat: StrategyTable, ex, rec: RunRecord) -> None:  # type: ignore[no-untyped-def]
    """No assumption or guarantee broken (the harness's monitor and the strategy's own
    successor table agree), the sector never mispredicted, every gait's A5 contract kept: the
    torque step right after each flag reached the next sector without a limit (checked here
    on the record, independently of the monitor)."""
    s = rec.summary()
    assert s["error"] is None and not s["primitive_failures"], s
    assert not s["assumption_violations"] and not s["guarantee_violations"], s
    assert s["resyncs"] == 0 and s["t_mismatches"] == 0 and not s["contract_misses"]
    flags = [st for st in rec.steps if st.state.get("flag")]
    assert flags, "no gait completed"
    for st in flags:
        if st.state.get("tau_r") or st.state.get("tau_l"):
            assert not any(st.env_measured.values()), st.step
            assert st.t_measured == (st.state["t"] + (1 if st.state["tau_r"] else -1)) % ex.cfg.N
    # the contract was put to Grasp Select: some gait asked for a positive rotation
    asked = [r for r in ex.prims.requests if r is not None]
    assert asked and min(asked) > 0.0
    # every limit the run met was answered with the strategy's gait
    assert _check_answers(strat, rec, _limit_onsets(rec, strat.M)) == len(flags)


def test_gait_planner_1_goes_from_t0_to_t3_without_assumption_violations():
    """N = 64 sectors (5.6 deg), the goal at the paper's t3 angle (GOAL = 3N/8 = 24); a grasp
    here turns the object 1-15 deg. With the A5 contract (the executor declares a finger
    without room for the step after the gait limited, Grasp Select gets ``min_rotation``)
    the run is clean with ``on_violation="stop"``."""
    strat, ex, rec = _planner_run("gait_planner_1", 64, max_steps=400)
    assert strat.params["GOAL"] == 24
    _check_clean_planner_run(strat, ex, rec)
    s = rec.summary()
    assert s["works"] and s["stop_reason"] == "goal t24 reached"
    assert s["visited_sectors"] == list(range(25))
    assert abs(s["net_rotation_deg"] - 135.0) < 5.625 / 2


def test_gait_planner_2_alternates_t1_t3_and_never_enters_t4():
    """N = 64: the paper's t1, t3, t4 angles are sectors 8, 24, 32. Two alternations t1 ->
    t3 -> t1 (ten: the slow test below), clean."""
    strat, ex, rec = _planner_run("gait_planner_2", 64, max_steps=1500, alternations=2)
    assert (strat.params["T_A"], strat.params["T_B"], strat.params["T_BAN"]) == (8, 24, 32)
    _check_clean_planner_run(strat, ex, rec)
    s = rec.summary()
    assert s["works"] and s["alternations"] == 2 and s["stop_reason"] == "alternations done"
    assert 32 not in s["visited_sectors"] and {8, 24} <= set(s["visited_sectors"])
    seq = [st.t_measured for st in rec.steps if st.t_measured is not None]
    # t1 -> t3 -> t1 twice, read off the measured sectors independently of the executor
    turns = [t for t in seq if t in (8, 24)]
    rounds = [t for n, t in enumerate(turns) if n == 0 or turns[n - 1] != t]
    assert rounds[:5] == [8, 24, 8, 24, 8]
    assert max(st.phi_deg for st in rec.steps) < 180.0 - 5.625 / 2


@pytest.mark.slow
def test_gait_planner_2_ten_alternations():
    strat, ex, rec = _planner_run("gait_planner_2", 64, max_steps=8000, alternations=10)
    _check_clean_planner_run(strat, ex, rec)
    s = rec.summary()
    assert s["works"] and s["alternations"] == 10
    assert 32 not in s["visited_sectors"]


def test_gait_planner_2_limit_right_after_a_gait_is_an_A5_violation():
    """The paper's Planner 2 failure: at N = 8 a sector (45 deg) is longer than a grasp's
    free rotation here, so without the A5 contract (the paper's executor and Grasp Select)
    a limit comes right after a gait. The executor stops with the monitor's A5 and returns
    the record."""
    _, ex, rec = _planner_run("gait_planner_2", 8, honour=False, max_steps=200,
                              a5_contract=False)
    assert rec.stop_reason == "assumption violation"
    assert [v["clause"] for v in rec.assumption_violations][:1] == ["A5"]
    assert not rec.works
    assert all(r is None for r in ex.prims.requests)  # nothing was asked of Grasp Select


def test_contract_misses_are_recorded_when_grasp_select_ignores_min_rotation():
    """With the contract but an adversarial Grasp Select that ignores ``min_rotation`` (the
    shortest-room target), the executor's check of the placed contact records the miss, and
    the limit right after the gait follows: the monitor's A5."""
    _, _, rec = _planner_run("gait_planner_1", 64, honour=False, worst=True, max_steps=300)
    assert rec.contract_misses
    miss = rec.contract_misses[0]
    assert miss["room_deg"] < miss["required_deg"]
    assert rec.stop_reason == "assumption violation"
    assert [v["clause"] for v in rec.assumption_violations] == ["A5"]
    assert rec.assumption_violations[0]["step"] > miss["step"]


def test_a5_contract_at_n8_fails_as_a_primitive_failure_not_an_assumption_violation():
    """The same run with a Grasp Select that honours ``min_rotation``: no target has the room
    a 45 deg sector asks for, so Grasp Select says so (``short_rotation``) and the run stops
    before the environment breaks A5."""
    _, _, rec = _planner_run("gait_planner_2", 8, max_steps=200)
    assert rec.stop_reason == "primitive failure"
    assert "short_rotation" in rec.primitive_failures[0]["detail"]
    assert not rec.assumption_violations
    # what was asked: more than the longest rotation a grasp gives here (about 15 deg)
    need = float(re.search(r"([0-9.]+) deg", rec.primitive_failures[0]["detail"]).group(1))
    assert need > 15.0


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


# ---------------------------------------------------------------------------- a stay finger lets go


class _SlippingPlant:
    """The kinematic plant, except that at the settle after the first placement the stay
    finger (the first of the settle's squeeze pair ``(stay, aux)``) is parked, off the object:
    what a physical plant does when the stay finger lets go while the auxiliary finger lands
    (issue 6: pybullet, ``track_bandwidth=100``, row 2.1). ``log``: ``(kind, squeeze, p at
    the start, moved fingers)`` of every segment."""

    def __init__(self, inner, hand, shape):  # type: ignore[no-untyped-def]
        self.inner, self.hand, self.shape = inner, hand, shape
        self.name = inner.name
        self.lost: int | None = None
        self.log: list[tuple[str, list[tuple[int, int]], list[bool], list[int]]] = []
        self._placed = False

    def state(self):  # type: ignore[no-untyped-def]
        return self.inner.state()

    def execute(self, seg):  # type: ignore[no-untyped-def]
        import dataclasses

        st = self.inner.state()
        moved = [i for i in range(st.theta.shape[0])
                 if np.max(np.abs(seg.theta[:, i] - st.theta[i])) > 1e-12]
        self.log.append((seg.kind, list(seg.squeeze), st.p.tolist(), moved))
        if seg.kind == "finger_move_place":
            self._placed = True
        elif seg.kind == "settle" and self._placed and self.lost is None:
            stay = seg.squeeze[0][0]
            park = park_configuration(self.hand, self.shape, stay, tuple(st.pose[:2]))
            theta = seg.theta.copy()
            theta[:, stay] = park
            seg = dataclasses.replace(seg, theta=theta)
            self.lost = stay
        return self.inner.execute(seg)

    def close(self) -> None:
        self.inner.close()


def _slipping_executor(prims=None):  # type: ignore[no-untyped-def]
    strat = strategy_table("gait_controller", M=3)
    env = _scripted_env({2: [0]})
    ex, rec = _executor(strat, env)
    ex.plant = _SlippingPlant(ex.plant, ex.hand, SHAPE)
    if prims is not None:
        ex.prims = prims
    return ex, rec


def test_a_stay_finger_that_lets_go_is_placed_again_without_being_squeezed():
    """The stay finger lets go while the auxiliary finger lands: the executor says so, the
    grasp is the two fingers that still touch, and the lost finger (its node still has it on)
    is placed again with the grasp squeezing the object, not itself (a squeezed finger is
    force-controlled in pybullet and would not follow its placement path)."""
    ex, rec = _slipping_executor()
    ex.run()
    lost = ex.plant.lost
    assert lost is not None
    for kind, squeeze, p, moved in ex.plant.log:
        squeezed = {f for pair in squeeze for f in pair}
        if kind.startswith("finger_move"):
            assert not squeezed & set(moved), (kind, squeeze, moved)
        # every squeezed finger touches when the segment starts
        assert all(p[f] for f in squeezed), (kind, squeeze, p)
    notes = [n for s in rec.steps for n in s.notes]
    assert any(n.startswith(f"stay finger {lost} lost contact") for n in notes), notes
    assert f"placed {lost}" in notes  # placed again
    assert rec.error is None and not rec.primitive_failures, (rec.error, rec.primitive_failures)


class _FailingLift(ScriptedPrimitives):
    """Scripted primitives whose Finger Move cannot lift any finger."""

    def lift(self, hs, finger):  # type: ignore[no-untyped-def]
        from gaitopt.primitives.state import MoveFailure

        return MoveFailure("collides", f"scripted: finger {finger} cannot be lifted", finger)


def test_a_failure_in_the_contact_phase_records_its_step():
    """A step that places a finger and then fails to lift another is in the record, with the
    placement: the record must not end with the step before (issue 6: the run looked as if a
    lifted finger had become the stay finger)."""
    hand = default_hand(SHAPE)
    ex, rec = _slipping_executor(_FailingLift(hand, SHAPE, MU))
    ex.run()
    assert rec.stop_reason == "primitive failure"
    fail = rec.primitive_failures[-1]
    assert fail["primitive"] == "finger_move" and "lift finger" in fail["detail"]
    last = rec.steps[-1]
    assert last.step == fail["step"]
    assert f"placed {ex.plant.lost}" in last.notes  # the re-placement before the lift
    json.dumps(rec.to_dict())


def test_a_finger_the_node_lifts_is_never_the_stay_finger():
    """Placing a finger in a node that also lifts one (only after a finger let go on its own:
    the strategy places or lifts in a step): the finger lifted right after the placement is
    the release, whatever the look-ahead of :meth:`Executor._predict_release` says."""
    from gaitopt.sim.executor import _Run

    strat = strategy_table("gait_controller", M=3)
    ex, _ = _executor(strat, None)
    st = ex.plant.state()
    st.p = np.array([True, False, True])  # 1 (the aux) off, 0 and 2 on
    nodes = [n for n in sorted(strat.nodes)
             if [bool(strat.state(n)[f"p{i}"]) for i in range(3)] == [False, True, True]]
    assert nodes
    for env in ({"l0": False, "l1": False, "l2": False},
                {"l0": True, "l1": False, "l2": False},
                {"l0": False, "l1": False, "l2": True}):
        for n in nodes:
            run_ = _Run(node=n, pair=(0, 2), latched=np.zeros(3, dtype=bool))
            stay, release = ex._choose_roles(run_, st, 1, env)
            assert (stay, release) == (2, 0), (n, env, stay, release)


def test_a_limit_at_the_start_is_an_assumption_violation_of_the_env_init() -> None:
    """In the pybullet map 8 runs started with finger 1 at a limit after the settle; the run
    raised ``InputError: ... no initial strategy node carries it`` from deep in the executor.
    The environment broke I_env (no limit at the start): recorded as an assumption violation,
    named by the monitor, and the run stops with its record."""
    from gaitopt.sim.api import RunConfig, run

    def limit_finger_1_at_start(step: int, env: dict, st: object) -> dict:  # type: ignore[type-arg]
        return {**env, "l1": True} if step == 0 else env

    rec = run(RunConfig(plant="kinematic", rotation_deg=10.0, frames=False),
              env_override=limit_finger_1_at_start)
    assert rec.stop_reason == "assumption violation"
    (v,) = rec.assumption_violations
    assert v["clause"] == "I_env" and v["step"] == -1
    assert "finger(s) [1] at a limit" in v["message"]
    assert not rec.works and rec.net_rotation_deg == 0.0 and not rec.guarantee_violations


# ---------------------------------------------------------------------------- a late landing


class _LateLandingPlant:
    """The kinematic plant, except that after the first placement's settle the placed tip
    does not touch yet (what pybullet measures when the object sits a little off the planned
    target); it touches at the first ``land`` segment unless ``never`` is set. ``log``: the
    kind and squeeze of every segment."""

    def __init__(self, inner, never: bool = False):  # type: ignore[no-untyped-def]
        self.inner, self.name, self.never = inner, inner.name, never
        self.log: list[tuple[str, list[tuple[int, int]]]] = []
        self._placed = False
        self.late: int | None = None

    def state(self):  # type: ignore[no-untyped-def]
        return self.inner.state()

    def execute(self, seg):  # type: ignore[no-untyped-def]
        self.log.append((seg.kind, list(seg.squeeze)))
        st = self.inner.execute(seg)
        if seg.kind == "finger_move_place":
            self._placed = True
        elif seg.kind == "settle" and self._placed and self.late is None:
            self.late = seg.squeeze[-1][1]
            st = st.copy()
            st.p[self.late] = False
        elif seg.kind == "land" and self.never:
            st = st.copy()
            st.p[self.late] = False
        return st

    def close(self) -> None:
        self.inner.close()


@pytest.mark.parametrize("never", [False, True])
def test_a_placed_tip_that_has_not_touched_yet_is_given_time_to_land(never):
    """The placed tip does not touch at the end of the settle: the executor holds the object
    with the old pair and the new one (whose controller closes the tip in) for up to
    ``LANDING_S`` and goes on when it touches; a tip that never touches is still the named
    Finger Move failure."""
    strat = strategy_table("gait_controller", M=3)
    ex, rec = _executor(strat, _scripted_env({2: [0]}))
    ex.plant = _LateLandingPlant(ex.plant, never=never)
    ex.run()
    late = ex.plant.late
    assert late is not None
    lands = [sq for kind, sq in ex.plant.log if kind == "land"]
    assert len(lands) == 1
    assert len(lands[0]) == 2 and lands[0][1][1] == late  # the old pair and the new one
    fails = [f["detail"] for f in rec.primitive_failures]
    if never:
        assert fails == [f"finger {late} placed but no contact measured"]
    else:
        assert not fails and rec.error is None, (fails, rec.error)
