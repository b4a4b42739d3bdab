"""Evaluate a point-wise function on component arrays ("scalarised" vmap).

``jax.vmap`` of a material's ``stress(F (3, 3), state)`` turns every 3×3
matrix product into a batched ``dot_general`` with tiny contracting
dimensions, plus layout transposes around it; on XLA:CPU these run far below
the speed of plain elementwise loops. :func:`scalarize` instead traces the
point function once (``jax.make_jaxpr`` on one point) and re-evaluates the
jaxpr with every point-level array held as a numpy *object* array of the same
shape whose entries are the per-element component arrays, each of shape
``(n,)``. The result is pure elementwise code over the element axis, which XLA
fuses into a few long vectorised loops. The arithmetic is the same sequence of
operations as the point function, so results agree with ``vmap`` to rounding.

The jaxpr is evaluated twice: once on symbolic entries (:class:`_Graph`: each distinct
elementwise operation one node, with its cost and its uses) and then on the component
arrays, stage by stage (:meth:`_Graph.emit`): a value that several operations use and
that costs enough to recompute is computed once and stored before its users
(:func:`store_values`). XLA:CPU otherwise fuses every output component with everything
it depends on and recomputes the shared values in each (the viscoelastic stress did
4.7× the arithmetic of its ``vmap`` form; now 0.9×).

How each primitive is evaluated is one rule table, :data:`RULES` (primitive name
→ rule): structural primitives (slice, transpose, reshape, broadcast, concatenate
…) only rearrange the entries, ``dot_general`` and the reductions become explicit
sums over entries, and the elementwise primitives (:data:`ELEMENTWISE`) apply to
each entry through a backend's ``apply`` (jnp arrays here; the table is
independent of what an entry is). A jaxpr with a primitive outside the table raises
:class:`Unsupported` before anything is evaluated; :func:`scalarize` then warns
once per function and primitive, and the caller falls back to ``vmap``.
"""

from __future__ import annotations

import itertools
import warnings
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.extend.core import Literal

__all__ = ["scalarize", "Unsupported", "RULES", "ELEMENTWISE", "evaluate", "check_supported"]

#: Primitives applied entry by entry (each entry a component array, or a scalar).
ELEMENTWISE = frozenset({
    "add", "sub", "mul", "div", "neg", "max", "min", "exp", "expm1", "log", "log1p",
    "sqrt", "rsqrt", "cbrt", "pow", "integer_pow", "erf", "erfc", "tanh", "abs", "sign",
    "eq", "ne", "gt", "ge", "lt", "le", "and", "or", "not", "select_n",
    "convert_element_type", "sin", "cos", "tan", "acos", "asin", "atan", "atan2", "sinh",
    "cosh", "square", "exp2", "logistic", "is_finite", "floor", "ceil", "round", "clamp",
    "nextafter", "rem",
})  # fmt: skip

#: Call-like primitives whose inner jaxpr is evaluated in place.
_CALLS = frozenset({"jit", "pjit", "closed_call", "core_call", "remat", "checkpoint",
                    "custom_jvp_call", "custom_vjp_call"})  # fmt: skip


class Unsupported(Exception):
    """The point function uses a primitive the scalariser does not know."""


def _obj(shape):
    return np.empty(shape, dtype=object)


def _lit(val):
    """A literal or constant point-level array as an object array of 0-d entries."""
    a = np.asarray(val)
    out = _obj(a.shape)
    for idx in np.ndindex(a.shape):
        out[idx] = a[idx]
    return out


def _index(ndim, *parts):
    """Full index tuple from (dims, positions) pairs."""
    idx = [0] * ndim
    for dims, pos in parts:
        for d, i in zip(dims, pos, strict=True):
            idx[d] = i
    return idx


def _dot_general(be, params, x, y):
    (cx, cy), (bx, by) = params["dimension_numbers"]
    xs, ys = x.shape, y.shape
    fx = [d for d in range(x.ndim) if d not in cx and d not in bx]
    fy = [d for d in range(y.ndim) if d not in cy and d not in by]
    bshape = [xs[d] for d in bx]
    shape = bshape + [xs[d] for d in fx] + [ys[d] for d in fy]
    out = _obj(tuple(shape))
    crange = list(itertools.product(*[range(xs[d]) for d in cx]))
    for idx in np.ndindex(tuple(shape)):
        ib = idx[: len(bx)]
        ifx = idx[len(bx) : len(bx) + len(fx)]
        ify = idx[len(bx) + len(fx) :]
        acc = None
        for ic in crange:
            ix = _index(x.ndim, (bx, ib), (fx, ifx), (cx, ic))
            iy = _index(y.ndim, (by, ib), (fy, ify), (cy, ic))
            term = be.apply("mul", {}, [x[tuple(ix)], y[tuple(iy)]])
            acc = term if acc is None else be.apply("add", {}, [acc, term])
        out[idx] = acc
    return out


def _reduce(be, prim, x, axes):
    keep = [d for d in range(x.ndim) if d not in axes]
    out = _obj(tuple(x.shape[d] for d in keep))
    for idx in np.ndindex(out.shape):
        sl = [slice(None)] * x.ndim
        for d, i in zip(keep, idx, strict=True):
            sl[d] = i
        vals = list(np.asarray(x[tuple(sl)]).ravel())
        acc = vals[0]
        for v in vals[1:]:
            acc = be.apply(prim, {}, [acc, v])
        out[idx] = acc
    return out


def _broadcast_in_dim(p, x):
    shape, dims = tuple(p["shape"]), p["broadcast_dimensions"]
    inter = [1] * len(shape)
    for i, d in enumerate(dims):
        inter[d] = x.shape[i]
    return np.broadcast_to(np.reshape(x, inter), shape).copy()


def _slice(p, x):
    st, lim = p["start_indices"], p["limit_indices"]
    strides = p["strides"] or (1,) * len(st)
    return x[tuple(slice(a, b, c) for a, b, c in zip(st, lim, strides, strict=True))]


def _iota(p):
    shape, dim = tuple(p["shape"]), p["dimension"]
    a = np.arange(shape[dim], dtype=np.dtype(p["dtype"]))
    a = a.reshape([-1 if d == dim else 1 for d in range(len(shape))])
    return _lit(np.broadcast_to(a, shape))


def _call(be, p, ins):
    cj = p.get("jaxpr") or p.get("call_jaxpr") or p.get("fun_jaxpr")
    inner = cj.jaxpr if hasattr(cj, "jaxpr") else cj
    return evaluate(inner, getattr(cj, "consts", ()), ins, be)


def _elementwise(be, prim, params, args):
    shape = np.broadcast_shapes(*(a.shape for a in args))
    out = _obj(shape)
    args = [np.broadcast_to(a, shape) for a in args]
    for idx in np.ndindex(shape):
        out[idx] = be.apply(prim, params, [a[idx] for a in args])
    return out


Rule = Callable[[Any, Any, dict, list], list]

#: primitive name -> rule(backend, eqn, params, inputs) -> outputs (object arrays)
RULES: dict[str, Rule] = {
    "dot_general": lambda be, e, p, ins: [_dot_general(be, p, *ins)],
    "reduce_sum": lambda be, e, p, ins: [_reduce(be, "add", ins[0], p["axes"])],
    "reduce_max": lambda be, e, p, ins: [_reduce(be, "max", ins[0], p["axes"])],
    "reduce_min": lambda be, e, p, ins: [_reduce(be, "min", ins[0], p["axes"])],
    "transpose": lambda be, e, p, ins: [np.transpose(ins[0], p["permutation"])],
    "reshape": lambda be, e, p, ins: [np.reshape(ins[0], p["new_sizes"])],
    "squeeze": lambda be, e, p, ins: [np.squeeze(ins[0], axis=tuple(p["dimensions"]))],
    "expand_dims": lambda be, e, p, ins: [np.expand_dims(ins[0], tuple(p["dimensions"]))],
    "broadcast_in_dim": lambda be, e, p, ins: [_broadcast_in_dim(p, ins[0])],
    "slice": lambda be, e, p, ins: [_slice(p, ins[0])],
    "concatenate": lambda be, e, p, ins: [np.concatenate(ins, axis=p["dimension"])],
    "stack": lambda be, e, p, ins: [np.stack(ins, axis=p.get("axis", p.get("dimension", 0)))],
    "iota": lambda be, e, p, ins: [_iota(p)],
    "copy": lambda be, e, p, ins: [ins[0]],
    "copy_p": lambda be, e, p, ins: [ins[0]],
    "optimization_barrier": lambda be, e, p, ins: list(ins),
    **{name: (lambda be, e, p, ins: _call(be, p, ins)) for name in _CALLS},
    **{
        name: (lambda be, e, p, ins: [_elementwise(be, e.primitive, p, ins)])
        for name in ELEMENTWISE
    },
}


def check_supported(jaxpr) -> None:
    """Raise :class:`Unsupported` naming the first primitive of ``jaxpr`` without a rule."""
    for eqn in jaxpr.eqns:
        name = eqn.primitive.name
        if name not in RULES:
            raise Unsupported(name)
        if name in _CALLS:
            p = eqn.params
            cj = p.get("jaxpr") or p.get("call_jaxpr") or p.get("fun_jaxpr")
            check_supported(cj.jaxpr if hasattr(cj, "jaxpr") else cj)


def evaluate(jaxpr, consts, args, backend) -> list:
    """Evaluate ``jaxpr`` on object arrays through :data:`RULES` with ``backend``.

    ``backend.apply(primitive, params, values)`` evaluates one elementwise
    primitive on entries; ``backend.const(value)`` turns a literal or constant
    entry into the backend's value.
    """
    env: dict = {}

    def read(v):
        if isinstance(v, Literal):  # typed as the jaxpr types it (a Python float is weak)
            return _lit(np.asarray(v.val, dtype=v.aval.dtype))
        return env[v]

    for v, c in zip(jaxpr.constvars, consts, strict=True):
        env[v] = _lit(c) if not isinstance(c, np.ndarray) or c.dtype != object else c
    for v, a in zip(jaxpr.invars, args, strict=True):
        env[v] = a
    for eqn in jaxpr.eqns:
        rule = RULES.get(eqn.primitive.name)
        if rule is None:
            raise Unsupported(eqn.primitive.name)
        outs = rule(backend, eqn, eqn.params, [read(v) for v in eqn.invars])
        if not eqn.primitive.multiple_results and len(outs) != 1:
            raise Unsupported(eqn.primitive.name)
        for v, o in zip(eqn.outvars, outs, strict=True):
            env[v] = o
    return [read(v) for v in jaxpr.outvars]


#: Cost of one elementwise primitive in :class:`_Graph` (an add or a multiply is 1).
_COST = {"div": 4, "rem": 4, "sqrt": 4, "rsqrt": 4, "cbrt": 12, "pow": 12, "exp": 8,
         "exp2": 8, "expm1": 8, "log": 8, "log1p": 8, "erf": 12, "erfc": 12, "tanh": 10,
         "logistic": 10, "sin": 10, "cos": 10, "tan": 12, "acos": 12, "asin": 12,
         "atan": 12, "atan2": 14, "sinh": 12, "cosh": 12}  # fmt: skip

#: A value used by two or more operations is computed once and stored when the work that
#: each further use would otherwise repeat reaches this many cost units (:data:`_COST`).
MATERIALISE_AT = 4

_OPS = {"add": jnp.add, "mul": jnp.multiply, "max": jnp.maximum, "min": jnp.minimum}


def _name(prim) -> str:
    return prim if isinstance(prim, str) else prim.name


def _key(v):
    """Identity of an operand for common-subexpression elimination."""
    if isinstance(v, _Node):
        return ("node", v.seq)
    a = np.asarray(v)
    return ("literal", a.dtype.str, a.shape, a.tobytes())


class _Node:
    """One value of the traced point function: a leaf entry or one elementwise operation."""

    __slots__ = ("seq", "prim", "params", "args", "uniform", "uses", "keep", "stage")

    def __init__(self, seq, prim, params, args, uniform):
        self.seq, self.prim, self.params, self.args = seq, prim, params, args
        self.uniform, self.uses, self.keep, self.stage = uniform, 0, False, 0

    @property
    def inputs(self):
        return [a for a in self.args if isinstance(a, _Node)]


class _Graph:
    """The point function as a graph of elementwise operations on component entries.

    :func:`evaluate` runs the jaxpr with this as its backend, so every entry becomes a
    :class:`_Node`; equal operations on equal operands are one node (common-subexpression
    elimination). :meth:`plan` then picks the values to store, and :meth:`emit`
    computes the graph on component arrays in stages.

    Why stages: XLA:CPU fuses every output component (the nine of a stress, each
    internal variable) into its own loop together with all it depends on, so a value
    that several components share is recomputed in each (the viscoelastic stress did
    ≈ 12× the arithmetic of its formula) and ``optimization_barrier`` does not stop it.
    A value that is used twice or more and costs at least :data:`MATERIALISE_AT`
    units to recompute is computed once, in an earlier stage, and read from memory after.
    """

    def __init__(self) -> None:
        self.nodes: list[_Node] = []
        self.memo: dict = {}

    def leaf(self, uniform: bool) -> _Node:
        node = _Node(len(self.nodes), None, {}, (), uniform)
        self.nodes.append(node)
        return node

    def apply(self, prim, params, vals):
        key = (_name(prim), tuple(sorted((k, repr(v)) for k, v in params.items())),
               tuple(_key(v) for v in vals))  # fmt: skip
        node = self.memo.get(key)
        if node is None:
            ins = [v for v in vals if isinstance(v, _Node)]
            node = _Node(len(self.nodes), prim, params, tuple(vals), all(v.uniform for v in ins))
            self.nodes.append(node)
            self.memo[key] = node
        return node

    def plan(self, outputs) -> None:
        """Count uses from the outputs back and mark the values to store (and their stages)."""
        live: list[_Node] = []
        seen: set[int] = set()
        stack = [v for o in outputs for v in o.ravel() if isinstance(v, _Node)]
        for v in stack:
            v.uses += 1
        while stack:
            node = stack.pop()
            if node.seq in seen:
                continue
            seen.add(node.seq)
            live.append(node)
            for v in node.inputs:
                v.uses += 1
                stack.append(v)
        self.live = sorted(live, key=lambda n: n.seq)
        eff: dict[int, int] = {}
        for node in self.live:  # in creation order: inputs first
            c = _COST.get(_name(node.prim), 1) if node.prim is not None else 0
            c += sum(eff[v.seq] for v in node.inputs)
            if node.prim is not None and not node.uniform and node.uses >= 2 \
                    and c >= MATERIALISE_AT:  # fmt: skip
                node.keep, c = True, 0
            eff[node.seq] = 0 if node.uniform else c
            node.stage = max((v.stage + v.keep for v in node.inputs), default=0)

    def emit(self, leaves: dict, outputs, n: int, store) -> list:
        """Compute the live graph stage by stage; ``store`` takes the values a stage keeps."""
        val: dict[int, Any] = dict(leaves)
        by_stage: dict[int, list[_Node]] = {}
        for node in self.live:
            if node.prim is not None:
                by_stage.setdefault(node.stage, []).append(node)
        for stage in sorted(by_stage):
            kept = []
            for node in by_stage[stage]:
                args = [val[a.seq] if isinstance(a, _Node) else a for a in node.args]
                val[node.seq] = _bind(node.prim, node.params, args, n)
                if node.keep:
                    kept.append(node.seq)
            if kept:
                for seq, v in zip(kept, store([val[s] for s in kept]), strict=True):
                    val[seq] = v
        return [_map_obj(o, lambda v: val[v.seq] if isinstance(v, _Node) else v) for o in outputs]


def _bind(prim, params, vals, n):
    """One elementwise primitive on entries: (n,) component arrays or scalars."""
    if isinstance(prim, str):
        return _OPS[prim](*vals)
    if any(jnp.ndim(v) == 1 for v in vals):
        vals = [v if jnp.ndim(v) == 1 else jnp.broadcast_to(jnp.asarray(v), (n,)) for v in vals]
    return prim.bind(*[jnp.asarray(v) for v in vals], **params)


def _map_obj(o, f):
    out = _obj(o.shape)
    for idx in np.ndindex(o.shape):
        out[idx] = f(o[idx])
    return out


def store_values(values: list) -> list:
    """Make XLA compute ``values`` (component arrays) in loops of their own and store them.

    On CPU a ``lax.cond`` on a predicate that XLA cannot fold (true for every
    non-NaN first entry, and both branches the identity) is a boundary no fusion
    crosses; on other backends the values pass through unchanged (XLA:GPU fuses
    siblings into multi-output loops itself, and a conditional would wait on the host).
    """
    if not values or jax.default_backend() != "cpu":
        return values
    first = values[0]
    pred = first[0] == first[0]
    return jax.lax.cond(pred, lambda v: v, lambda v: [x * 1 for x in v], values)


_WARNED: set[tuple[str, str]] = set()


def _warn_fallback(name: str, primitive: str) -> None:
    if (name, primitive) not in _WARNED:
        _WARNED.add((name, primitive))
        warnings.warn(
            f"{name}: primitive {primitive!r} has no scalariser rule; the solver evaluates "
            "this material with jax.vmap instead (correct, ~10–50 % slower on CPU). Add a "
            "rule to headimpact.solver._scalarize.RULES to remove this warning",
            RuntimeWarning,
            stacklevel=3,
        )


def _fill(shape, make):
    """An object array of ``shape`` with a fresh entry ``make()`` at every index."""
    out = _obj(tuple(shape))
    for idx in np.ndindex(out.shape):
        out[idx] = make()
    return out


def _from_obj(o, n, dtype):
    flat = [jnp.broadcast_to(jnp.asarray(v, dtype), (n,)) for v in o.ravel()]
    if not flat:
        return jnp.zeros((*o.shape, n), dtype)
    return jnp.stack(flat).reshape(*o.shape, n)


def scalarize(fn, example_args: tuple, n: int, name: str | None = None) -> Any:
    """Return ``g(*args)`` evaluating point function ``fn`` on batched inputs.

    ``example_args`` are point-level example pytrees (shapes/dtypes of one
    element); ``g`` takes the same pytrees with a trailing element axis of
    length ``n`` on every leaf and returns the outputs with a trailing element
    axis. Raises :class:`Unsupported` at trace time if ``fn`` uses a primitive
    without a rule (after warning once per ``name`` and primitive); callers
    fall back to ``jax.vmap``.
    """
    closed = jax.make_jaxpr(fn)(*example_args)
    try:
        check_supported(closed.jaxpr)
    except Unsupported as exc:
        _warn_fallback(name or getattr(fn, "__name__", "function"), str(exc))
        raise
    out_shape = jax.eval_shape(fn, *example_args)
    ex_leaves = jax.tree_util.tree_leaves(example_args)

    def g(*args):
        leaves = jax.tree_util.tree_leaves(args)
        # a leaf of its example's own shape (no element axis) is the same for every
        # element: its entries stay 0-d, so what depends on it alone is computed once
        uniform = [jnp.ndim(x) == len(e.shape) for x, e in zip(leaves, ex_leaves, strict=True)]
        graph = _Graph()
        sym = [_fill(e.shape, lambda u=u: graph.leaf(u))
               for e, u in zip(ex_leaves, uniform, strict=True)]  # fmt: skip
        outs = [np.asarray(o, dtype=object) for o in
                evaluate(closed.jaxpr, closed.consts, sym, graph)]  # fmt: skip
        graph.plan(outs)
        values = {}
        for x, so in zip(leaves, sym, strict=True):
            for idx in np.ndindex(so.shape):
                values[so[idx].seq] = x[idx]  # (n,) entry, or a 0-d one for a uniform leaf
        outs = graph.emit(values, outs, n, store_values)
        flat_out, tree = jax.tree_util.tree_flatten(out_shape)
        res = [_from_obj(o, n, s.dtype) for o, s in zip(outs, flat_out, strict=True)]
        return jax.tree_util.tree_unflatten(tree, res)

    return g
