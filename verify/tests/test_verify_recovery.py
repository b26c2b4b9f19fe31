"""Recovery from assumption violations under hypothesis: the environment breaks A4 and A5 at
steps hypothesis picks; every execution keeps P1 and returns to its goals after each
recovery (``gaitopt_verify.stateful.recovery_machine``)."""

from __future__ import annotations

import functools

import pytest
from gaitopt_verify.stateful import MachineViolation, recovery_machine, run_machine

from gaitopt.sim.api import strategy_table
from gaitopt.sim.recovery import Recovery
from gaitopt.spec import load

CASES = [("gait_planner_2", {"M": 3, "N": 8}), ("gait_planner_1", {"M": 3, "N": 8}),
         ("gait_controller", {"M": 3})]


@functools.cache
def _spec(name: str, items: tuple[tuple[str, int], ...]):  # type: ignore[no-untyped-def]
    return load(name, dict(items))


def _machine(name: str, params: dict[str, int], kinds: tuple[str, ...], log: list):  # type: ignore[no-untyped-def]
    spec = _spec(name, tuple(sorted(params.items())))
    N = params.get("N", 8)
    return recovery_machine(spec, lambda: strategy_table(name, M=3, N=N),
                            lambda: Recovery(spec, kinds, compare=False), log=log)


@pytest.mark.parametrize(("name", "params"), CASES, ids=[c[0] for c in CASES])
def test_breaking_a4_and_a5_keeps_p1_and_returns_to_the_goals(name, params):  # type: ignore[no-untyped-def]
    log: list = []
    got = run_machine(_machine(name, params, ("resync", "resynth", "patch", "weaken"), log),
                      max_examples=15, steps=25)
    assert got is None, got
    # the breaks did happen, and were recovered from (no break: nothing was tested)
    clauses = {c for c, _, _ in log}
    assert "A4" in clauses and ("A5" in clauses or name == "gait_controller"), log
    assert all(kind in ("resync", "resynth", "patch", "answered by the patch")
               for _, _, kind in log), log


def test_patch_first_keeps_p1_and_returns_to_the_goals():  # type: ignore[no-untyped-def]
    """The ladder with the patch tried first (re-synthesis only where the patch fails)."""
    log: list = []
    got = run_machine(_machine("gait_planner_2", {"M": 3, "N": 8}, ("patch", "resynth"), log),
                      max_examples=10, steps=25)
    assert got is None, got
    assert "patch" in {kind for _, _, kind in log}, log


def test_the_machine_catches_a_recovery_that_loses_p1(monkeypatch):  # type: ignore[no-untyped-def]
    """A broken recovery (it goes on from a node with a single finger on) is caught as P1."""
    import gaitopt.sim.recovery as rmod

    real = rmod.Recovery.recover

    def bad(self, table, node, env, p, t, clause):  # type: ignore[no-untyped-def]
        out = real(self, table, node, env, p, t, clause)
        single = [n for n in out.table.nodes
                  if sum(bool(out.table.state(n)[f"p{i}"]) for i in range(3)) == 1] \
            if out.table is not None else []
        if single:
            out.node = single[0]
        return out

    spec = _spec("gait_controller", (("M", 3),))
    # a table with a one-finger node to jump to: the strategy plus a node of its own
    from gaitopt.sim.strategy import StrategyTable

    def table():  # type: ignore[no-untyped-def]
        data = {"spec": "gait_controller", "params": {"M": 3}, "env": ["l0", "l1", "l2"],
                "sys": ["p0", "p1", "p2"], "nodes": [dict(n) for n in
                                                     strategy_table("gait_controller", M=3)
                                                     .nodes.values()]}
        k = max(n["id"] for n in data["nodes"]) + 1
        data["nodes"].append({"id": k, "state": {"l0": True, "l1": False, "l2": False,
                                                 "p0": True, "p1": False, "p2": False},
                              "initial": False, "succ": [k]})
        return StrategyTable(data)

    monkeypatch.setattr(rmod.Recovery, "recover", bad)
    machine = recovery_machine(spec, table, lambda: Recovery(spec, ("resync",), compare=False))
    got = run_machine(machine, max_examples=30, steps=25)
    assert isinstance(got, MachineViolation) and got.clause == "P1", got
