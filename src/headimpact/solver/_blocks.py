r"""Gradient blocks: the voxel cubes of a mesh on the uniform path, the other elements apart.

On a voxel mesh every element is the same cube, so its uniform gradient
:math:`B_{aJ}` (and its hourglass vectors) is one (8, 3) matrix, and the element
loops are matrix products over the element axis (:func:`~headimpact.solver._kernel.
gradient`). A mesh where only part of the elements are that cube — a resolved CSF
layer (:func:`headimpact.geometry.resolve_layer`), smoothed interfaces — took the
per-element path for all of them, ≈ 4.5× the cost per element
(``benchmarks/NOTES.md``). :func:`headimpact.solver._model.build_model` sorts such a
mesh into two blocks instead: the cubes first, on the uniform path, then the rest,
each with its own B and element constants (:class:`Blocks`). :class:`BlockedElement`
is the element of such a model: it runs its base element on each block and joins
the results along the trailing element axis, so nothing else in the step knows the
blocks are there.

A multi-point element (``hex8-sri``) is split too: its integration-point arrays are
point-major over the whole element axis (point q of element e at q·n + e), so
:class:`BlockedElement` cuts and joins them per point, each block's points
point-major over its own elements (:func:`split_points`, :func:`join_points`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from headimpact.solver import _kernel as k
from headimpact.solver.elements import Element

__all__ = ["Blocks", "BlockedElement", "gradient", "split", "join", "split_points", "join_points"]


class Blocks(NamedTuple):
    """A per-block value: the uniform block's (shared B, its constants) and the rest's."""

    uniform: Any
    rest: Any


def split(tree, n_uniform: int):
    """A pytree of arrays with a trailing element axis as its (uniform, rest) parts."""
    return (
        jax.tree_util.tree_map(lambda x: x[..., :n_uniform], tree),
        jax.tree_util.tree_map(lambda x: x[..., n_uniform:], tree),
    )


def join(a, b):
    """Inverse of :func:`split`: the two parts' leaves joined along the trailing axis."""
    return jax.tree_util.tree_map(lambda x, y: jnp.concatenate([x, y], axis=-1), a, b)


def split_points(tree, n_uniform: int, n: int, n_points: int):
    """:func:`split` for leaves with an element axis (``n``) or a point-major one.

    A point-major leaf (trailing length ``n_points · n``) is cut at ``n_uniform`` in
    each point's slice.
    """

    def cut(x, lo, hi):
        if n_points > 1 and x.shape[-1] == n_points * n:
            y = x.reshape(*x.shape[:-1], n_points, n)[..., lo:hi]
            return y.reshape(*x.shape[:-1], n_points * (hi - lo))
        return x[..., lo:hi]

    return (
        jax.tree_util.tree_map(lambda x: cut(x, 0, n_uniform), tree),
        jax.tree_util.tree_map(lambda x: cut(x, n_uniform, n), tree),
    )


def join_points(a, b, n_uniform: int, n_rest: int, n_points: int):
    """Inverse of :func:`split_points`: point-major leaves interleaved point by point."""

    def glue(x, y):
        points = x.shape[-1] == n_points * n_uniform and y.shape[-1] == n_points * n_rest
        if n_points > 1 and points:
            x = x.reshape(*x.shape[:-1], n_points, n_uniform)
            y = y.reshape(*y.shape[:-1], n_points, n_rest)
            z = jnp.concatenate([x, y], axis=-1)
            return z.reshape(*z.shape[:-2], n_points * (n_uniform + n_rest))
        return jnp.concatenate([x, y], axis=-1)

    return jax.tree_util.tree_map(glue, a, b)


def gradient(c, B):
    """:func:`~headimpact.solver._kernel.gradient` of corner values ``c`` for any B, blocks too."""
    if not isinstance(B, Blocks):
        return k.gradient(c, B)
    cu, cr = split(c, c.shape[-1] - B.rest.shape[-1])
    return join(k.gradient(cu, B.uniform), k.gradient(cr, B.rest))


@dataclass(frozen=True)
class BlockedElement:
    """The :class:`~headimpact.solver.elements.Element` ``base`` on a mesh in two gradient blocks.

    ``data`` and ``B`` of every method are :class:`Blocks`; the other array
    arguments are whole (the trailing element axis over both blocks, the first
    ``n_uniform`` elements the uniform block's; a multi-point element's point arrays
    point-major over all ``n_elements``) and so are the results.
    """

    base: Element
    n_uniform: int
    n_elements: int

    def __post_init__(self) -> None:
        if not 0 < self.n_uniform < self.n_elements:
            raise ValueError(f"a split needs 0 < {self.n_uniform} < {self.n_elements} elements")

    @property
    def name(self) -> str:
        return self.base.name

    @property
    def n_points(self) -> int:
        return self.base.n_points

    @property
    def stabilisation(self) -> str:
        return self.base.stabilisation

    def _map(self, fn, data: Blocks, B: Blocks | None, *xs):
        nu, n, nq = self.n_uniform, self.n_elements, self.base.n_points
        head, tail = split_points(xs, nu, n, nq)
        if B is None:
            a, b = fn(data.uniform, *head), fn(data.rest, *tail)
        else:
            a, b = fn(data.uniform, B.uniform, *head), fn(data.rest, B.rest, *tail)
        return join_points(a, b, nu, n - nu, nq)

    def prepare(self, ref, shear_modulus, bulk_modulus):
        """The base element's constants of each block (numpy, reference order of ``ref``)."""
        n = self.n_uniform
        cut = (lambda x: x[:n], lambda x: x[n:])
        parts = [
            self.base.prepare(type(ref)(*(c(x) for x in ref)), c(shear_modulus), c(bulk_modulus))
            for c in cut
        ]  # fmt: skip
        return Blocks(*parts)

    def gradients(self, data, B, cu):
        return self._map(self.base.gradients, data, B, cu)

    def forces(self, data, B, volume, cu, P, P_mean, aux):
        return self._map(self.base.forces, data, B, volume, cu, P, P_mean, aux)

    def stabilisation_energy(self, data, aux):
        return self._map(self.base.stabilisation_energy, data, None, aux)

    def stiffness(self, data, B, volume, cu, lam, mu):
        return self._map(self.base.stiffness, data, B, volume, cu, lam, mu)

    def stiffening(self, data, B, H, share):
        return self._map(self.base.stiffening, data, B, H, share)

    def point_volumes(self, data, volume):
        return self._map(self.base.point_volumes, data, None, volume)
