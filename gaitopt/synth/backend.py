"""BDD backends behind a registry: ``cudd`` (dd.cudd, C, the default) and ``autoref`` (pure Python).

Both expose the same ``dd`` API; the few operations whose fast path differs (the fused
``and_exists``) are wrapped here so the solver is written once.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from gaitopt.registry import Registry

#: a ``dd`` BDD node (``dd.cudd.Function`` or ``dd.autoref.Function``)
Node = Any


@dataclass
class Backend:
    """A fresh BDD manager plus the backend-specific fused operations.

    ``bdd`` is the ``dd`` manager; ``and_exists(u, v, qvars)`` returns ``exists qvars. u & v``.
    """

    name: str
    bdd: Any
    and_exists: Callable[[Node, Node, Iterable[str]], Node]

    def set_reordering(self, on: bool) -> None:
        """Turn dynamic variable reordering on or off (CUDD: sifting; autoref: Rudell sifting)."""
        self.bdd.configure(reordering=on)


BACKENDS: Registry[Callable[[], Backend]] = Registry("BDD backend")


@BACKENDS.register("cudd")
def _make_cudd() -> Backend:
    import dd.cudd as cudd

    bdd = cudd.BDD()
    return Backend("cudd", bdd, lambda u, v, q: cudd.and_exists(u, v, list(q)))


@BACKENDS.register("autoref")
def _make_autoref() -> Backend:
    import dd.autoref as autoref

    bdd = autoref.BDD()

    def and_exists(u: Node, v: Node, qvars: Iterable[str]) -> Node:
        return bdd.exist(list(qvars), u & v)

    return Backend("autoref", bdd, and_exists)


def make_backend(name: str = "cudd", source: str | None = None) -> Backend:
    """A new BDD manager of the backend called ``name`` (unknown names list the valid ones)."""
    return BACKENDS.get(name, source)()
