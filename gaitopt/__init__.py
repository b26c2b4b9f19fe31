"""gaitopt: finger gaiting with controllers that are correct by construction.

Reference: "Towards Formal Synthesis of Reactive Controllers for Dexterous Robotic Manipulation"
(ICRA 2012). Layers: ``gaitopt.core`` (pure numpy math), ``gaitopt.spec`` / ``gaitopt.synth``
(GR(1) specs and synthesis), ``gaitopt.primitives`` (Table I primitives), ``gaitopt.sim``
(plants and executor), ``gaitopt.campaign`` (batch runs), ``gaitopt_verify`` (the harness).
"""

from gaitopt.errors import GaitoptError, InputError

__all__ = ["GaitoptError", "InputError", "__version__"]
__version__ = "0.1.0"
