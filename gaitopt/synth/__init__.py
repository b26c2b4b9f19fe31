"""Symbolic GR(1) synthesis on BDDs: realizability, strategies, counterstrategies, cores."""
