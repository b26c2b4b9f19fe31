"""BDD backends behind a registry: ``cudd`` (dd.cudd, C, the default) and ``autoref`` (pure Python).

Both expose the same ``dd`` API; the few operations whose fast path differs (the fused
``and_exists``) are wrapped here so the solver is written once.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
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

    def pick_iter(self, u: Node, care_vars: Sequence[str]) -> Iterator[dict[str, bool]]:
        """The satisfying assignments of ``u`` over ``care_vars``, in lexicographic order.

        ``care_vars`` is an ordered sequence of bit names; assignments come False before True
        on each bit in that order, so the order is the same in every process. ``dd``'s own
        ``pick_iter`` expands the don't-care bits of each cube in ``set`` order, which depends
        on ``PYTHONHASHSEED``: strategies built with it were numbered (and could choose)
        differently from one process to the next. Bits of ``u``'s support missing from
        ``care_vars`` are left out of the assignments (callers pass every bit they decode).
        Lazy: enumerating ``k`` assignments costs ``O(k * len(care_vars))`` cofactors.
        """
        bdd = self.bdd
        care = list(care_vars)
        n = len(care)
        if u == bdd.false:
            return
        if n == 0:
            yield {}
            return
        # Depth first with an explicit stack (no self-referencing closure: an abandoned iterator
        # is freed at once, with the nodes it holds, not later by the cycle collector in an order
        # that can free the manager first). Each entry is (node, depth, assignment so far, value
        # of care[depth] to try); True is pushed under False, so False comes first.
        stack: list[tuple[Node, int, tuple[bool, ...], bool]] = [(u, 0, (), True),
                                                                 (u, 0, (), False)]
        while stack:
            w, k, acc, val = stack.pop()
            w = bdd.let({care[k]: val}, w)
            if w == bdd.false:
                continue
            path = (*acc, val)
            if k + 1 == n:
                yield dict(zip(care, path, strict=True))
                continue
            stack.append((w, k + 1, path, True))
            stack.append((w, k + 1, path, False))

    def pick(self, u: Node, care_vars: Sequence[str]) -> dict[str, bool] | None:
        """The first assignment of :meth:`pick_iter`, or None when ``u`` is false."""
        return next(self.pick_iter(u, care_vars), None)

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
