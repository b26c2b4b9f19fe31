"""Benchmarks behind `gaitopt bench ...`: they print figures, they assert nothing."""
