"""Contracts of the abstraction, hypothesis over geometry, friction and hand placement.

What our primitives guarantee by construction is asserted (a returned grasp is force closure,
a returned path is collision free, a lifted finger is parked without a limit); A4 and A5 are
properties of the geometry that the sweep maps (``python -m
gaitopt_verify.contracts``): here every result must be reported with its parameters.
"""

from __future__ import annotations

import math

import pytest
from gaitopt_verify.contracts import CONTRACTS, contract_case
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitopt.errors import InputError, UnknownNameError

CASE = st.tuples(
    st.floats(0.06, 0.08), st.floats(1.0, 1.3), st.floats(20.0, 45.0),
    st.integers(0, 10_000), st.floats(math.pi / 2 - 0.3, math.pi / 2 + 0.3))


def _check(a: float, ratio: float, mu: float, seed: int, psi0: float) -> None:
    results = contract_case(a, ratio * a, mu, seed=seed, psi0=psi0)
    assert [r.contract for r in results] == list(CONTRACTS)
    for r in results:
        assert r.status in ("holds", "fails", "skipped")
        assert r.params["a"] == a and r.params["mu_deg"] == mu and r.params["seed"] == seed
        assert r.detail
    by = {r.contract: r for r in results}
    if by["GS_FC"].status == "fails":
        # only an empty choice may fail this contract: a grasp returned must be FC
        assert by["GS_FC"].detail.startswith("Grasp Select returned no grasp")
    if by["FM_place"].status == "fails":
        assert by["FM_place"].detail.startswith("Finger Move could not place")
    if by["FM_lift"].status == "fails":
        assert by["FM_lift"].detail.startswith("Finger Move could not lift")
    # the parked finger of a lift is off the object: its limit is cleared (A2) whenever the
    # lift exists
    if by["FM_lift"].status == "holds":
        assert by["A2"].status == "holds", by["A2"].detail
    if by["A5"].status != "skipped":
        assert by["A5"].value is not None and by["A5"].value >= 0.0


@settings(max_examples=3)
@given(CASE)
def test_contracts_report_with_their_parameters(case):
    _check(*case)


@pytest.mark.deep
@settings(max_examples=60)
@given(CASE)
def test_contracts_report_with_their_parameters_deep(case):
    _check(*case)


def test_a_whole_turn_per_sector_is_beyond_the_primitives():
    """A5 is a real check: with N = 2 the next sector boundary is up to 180 deg away, which no
    two-finger grasp of 3 cm fingers rotates without a limit."""
    for seed in range(4):
        by = {r.contract: r for r in contract_case(0.07, 0.077, 40.0, seed=seed, N=2)}
        if by["A5"].status != "skipped":
            assert by["A5"].status == "fails" and by["A5"].value < 180.0
            assert by["A5"].params["N"] == 2
            return
    pytest.skip("no sampled case reached the A5 check")


def test_bad_contract_input():
    with pytest.raises(InputError, match="mu_deg"):
        contract_case(0.07, 0.07, 95.0)
    with pytest.raises(InputError, match="N"):
        contract_case(0.07, 0.07, 40.0, N=0)
    with pytest.raises(UnknownNameError, match="ours"):
        contract_case(0.07, 0.07, 40.0, primitives="best")
