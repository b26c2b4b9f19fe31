"""M > 3 fingers: the viability kernel over M (M - 1) roles and its aux-finger policies, the
relabelled strategy view, the mapping at M = 4 and 5, the three specs at M = 4 and 5 through
the harness's checker, and (slow) the closed loop turning Table II row 1 at M = 4 and 5."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from gaitopt.core.hand import default_hand
from gaitopt.core.shapes import Ellipse
from gaitopt.errors import InputError
from gaitopt.primitives.viability import ViabilityKernel, aux_groups, roles
from gaitopt.sim.api import RunConfig, run, strategy_table
from gaitopt.sim.mapping import load_mapping
from gaitopt.sim.strategy import RelabeledStrategy

SHAPE = Ellipse(0.06, 0.078)
#: a friction angle at which, on the coarse test grid, every policy's kernel has both viable
#: states and states removed in later sweeps (at 45 deg "all" is empty there)
MU = 60.0


def _kernel(M: int, policy: Any, n_u: int = 24, n_phi: int = 48,
            mu: float = MU) -> ViabilityKernel:
    hand = default_hand(SHAPE, M=M)
    return ViabilityKernel(hand, SHAPE, mu, 1, n_u, n_phi, 0.0, math.radians(0.5),
                           math.radians(1.0), 5e-4, 4 * math.pi, (0.0, 0.0), n_u, False,
                           False, 0.0, aux_policy=policy).build()


def _brute_viable(k: ViabilityKernel) -> set[tuple[int, ...]]:
    """Independent fixed point with python loops over every role, aux group and landing:
    z is kept while, for every aux group of its role, some landing of a finger of the group
    has its successors kept (robust off, no early declaration, tie 0: both successors where
    the two rotations are equal)."""
    n_u, n_phi = k.n_u, k.n_phi
    dphi = 2 * math.pi / n_phi
    groups = aux_groups(k.hand.M, k.aux_policy)
    choices: dict[tuple[int, ...], list[list[list[tuple[int, ...]]]]] = {}
    for s, x in roles(k.hand.M):
        for es in (0, 1):
            for iu in range(n_u):
                for ip in range(n_phi):
                    Rs = float(k.R[s, es, iu, ip])
                    per_group = []
                    for g in groups[(s, x)]:
                        succ = []
                        if Rs > 0:
                            for a in g:
                                for ea in (0, 1):
                                    for ja in range(n_u):
                                        if not (k.fc[iu, ja] and k.place[a, ea, ja, ip]):
                                            continue
                                        Ra = float(k.R[a, ea, ja, ip])
                                        stop = min(Rs, Ra)
                                        if stop < k.min_advance:
                                            continue
                                        c = (ip + int(np.rint(stop / dphi))) % n_phi
                                        nxt = [(s, a, es, iu, c) if Ra <= Rs
                                               else (a, s, ea, ja, c)]
                                        if Ra == Rs:
                                            # a tie (e.g. both at the horizon): either
                                            # finger's limit may fire, both must be kept
                                            nxt.append((a, s, ea, ja, c))
                                        succ.append(nxt)
                        per_group.append(succ)
                    choices[(s, x, es, iu, ip)] = per_group
    S = set(choices)
    while True:
        S2 = {z for z in S if all(any(all(d in S for d in nxt) for nxt in g)
                                  for g in choices[z])}
        if S2 == S:
            return S
        S = S2


def _viable_set(k: ViabilityKernel) -> set[tuple[int, ...]]:
    out = set()
    for r, (s, x) in enumerate(k.roles):
        for es, iu, ip in zip(*np.nonzero(np.isinf(k.value[r])), strict=True):
            out.add((s, x, int(es), int(iu), int(ip)))
    return out


@pytest.mark.parametrize("policy", ["any", "all", "table"])
def test_m4_kernel_matches_a_brute_force_fixed_point(policy: str) -> None:
    pol: Any = strategy_table("gait_controller", M=4).aux_choices() if policy == "table" \
        else policy
    k = _kernel(4, pol)
    S = _brute_viable(k)
    assert _viable_set(k) == S
    # not vacuous: viable states, and states removed only in later sweeps
    assert len(S) > 200 and int((k.layer > 0).sum()) > 50


def test_aux_policies_nest_and_coincide_at_m3() -> None:
    k3 = [_kernel(3, p) for p in ("any", "all",
                                  strategy_table("gait_controller", M=3).aux_choices())]
    for k in k3[1:]:
        np.testing.assert_array_equal(k.value, k3[0].value)
    k_any, k_all = _kernel(4, "any"), _kernel(4, "all")
    k_tab = _kernel(4, strategy_table("gait_controller", M=4).aux_choices())
    v_any, v_all, v_tab = (np.isinf(k.value) for k in (k_any, k_all, k_tab))
    # "all" asks every off finger, the strategy's table some of them, "any" one
    assert np.all(v_all <= v_tab) and np.all(v_tab <= v_any)
    assert v_all.sum() < v_any.sum()


def test_aux_policy_rejects_a_finger_that_is_not_off() -> None:
    with pytest.raises(InputError, match="aux_policy"):
        aux_groups(4, {(0, 1): (1,)})
    with pytest.raises(InputError, match="aux_policy"):
        aux_groups(4, "some")


def test_relabelled_strategy_swaps_two_off_fingers() -> None:
    t = strategy_table("gait_controller", M=4)
    view = RelabeledStrategy(t)
    init = t.initial({f"l{i}": False for i in range(4)})
    # find a node with one limited grasping finger and two fingers off
    node = next(n for n in t.nodes if sum(t.state(n)[f"p{i}"] for i in range(4)) == 2
                and sum(t.state(n)[f"l{i}"] for i in range(4)) == 1)
    st = t.state(node)
    off = [i for i in range(4) if not st[f"p{i}"]]
    on = [i for i in range(4) if st[f"p{i}"]]
    assert view.swappable(node, off[0], off[1])
    assert not view.swappable(node, off[0], on[0])
    env = {f"l{i}": st[f"l{i}"] for i in range(4)}
    before = [t.state(m) for m in t.successors(node, env)]
    view.swap(off[0], off[1])
    assert view.state(node) == {**st}  # unchanged by the exchange
    after = [view.state(m) for m in view.successors(node, env)]
    assert len(before) == len(after) > 0
    for b, a in zip(before, after, strict=True):
        assert a[f"p{off[0]}"] == b[f"p{off[1]}"] and a[f"p{off[1]}"] == b[f"p{off[0]}"]
        assert a[f"p{on[0]}"] == b[f"p{on[0]}"]
    assert view.initial_or_none({f"l{i}": False for i in range(4)}) == init
    view.swap(off[0], off[1])
    assert view.identity


def test_mapping_acts_on_one_minimal_grasp_and_moves_fingers_in_superpositions() -> None:
    m = load_mapping()
    three_on = {"l0": True, "l1": False, "l2": False, "l3": False,
                "p0": True, "p1": True, "p2": False, "p3": True}
    rule = m.rule_for(three_on, 4)
    assert rule is not None and rule.primitive == "finger_move"
    pair = {**three_on, "p3": False}
    rule = m.rule_for(pair, 4)
    assert rule is not None and rule.primitive == "grasp_select"
    rule = m.rule_for({**pair, "l0": False}, 4)
    assert rule is not None and rule.primitive == "manipulate"


@pytest.mark.parametrize("M", [4, 5])
@pytest.mark.parametrize("name", ["gait_controller", "gait_planner_1", "gait_planner_2"])
def test_specs_at_m_synthesize_pass_the_checker_and_are_mapped(name: str, M: int) -> None:
    from gaitopt_verify.checker import check_strategy

    from gaitopt.spec import load

    params = {"M": M, "N": 8} if name != "gait_controller" else {"M": M}
    t = strategy_table(name, M=M, N=8)
    res = check_strategy({"nodes": list(t.nodes.values()), "env": t.env, "sys": t.sys,
                          "spec": t.spec, "params": t.params}, load(name, params))
    assert res.ok, (res.clause, res.counterexample)
    load_mapping().check_strategy({"nodes": list(t.nodes.values())}, M, name)


@pytest.mark.slow
@pytest.mark.parametrize("M", [4, 5])
def test_closed_loop_turns_table2_row1_720_deg_with_m_fingers(M: int) -> None:
    rec = run(RunConfig(plant="kinematic", M=M, rotation_deg=720, frames=False))
    s = rec.summary()
    assert s["works"], s["stop_reason"]
    assert s["net_rotation_deg"] >= 720 - 1e-6
    assert not s["assumption_violations"] and not s["guarantee_violations"]
