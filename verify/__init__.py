"""gaitopt's formal verification harness (installed as the package ``gaitopt_verify``).

Explicit-state model checking of strategies, runtime monitors on execution traces, contracts of
the abstraction, and mutation testing of the harness itself. It shares no code with the BDD
synthesizer in ``gaitopt.synth``.
"""
