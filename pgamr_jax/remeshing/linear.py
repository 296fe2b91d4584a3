"""`linear_call` (a linear map evaluated with a transpose written by hand), made batchable.

`jax.custom_derivatives.linear_call(f, f_t, res, x)` evaluates `f(res, x)`, linear in `x`, and reverse mode
transposes it by calling `f_t(res, ct)` instead of transposing f's operations one by one: the remesh and the
interpolation use it to be each other's transpose. JAX gives the primitive no batching rule, so `jax.vmap` of
anything that calls it (and `jax.jacfwd`, which is a vmap of `jax.jvp`) fails. The rule registered here batches it
as a linear call again, with the batch axis in front: the constants and residuals keep their own batching (under
jacfwd the residuals are the unbatched primal values, which the batched map then reads once, not as broadcast
copies), every linear input is batched, and the transpose is batched with its own constants unbatched, the
residuals as in the map and the cotangents batched, so that a batched map still transposes with the hand-written
transpose.

It reaches into JAX's internals (`jax._src`): the primitive and the batching interpreter. The project pins the JAX
versions it is tested with; `tests/remeshing/test_linear.py` checks vmap, jacfwd, and vmap of gradients against the
same functions without the rule.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import jax
from jax._src.custom_derivatives import linear_call, linear_call_p
from jax._src.interpreters import batching

__all__ = ["linear_call", "linear_in_second"]


def linear_in_second(f: Callable, f_t: Callable, add_first: Callable) -> Callable:
    """f(a, b), linear in b with the transpose f_t(a, ct), as a `jax.custom_jvp`: the tangent in b is
    `linear_call(f, f_t, a, b_dot)`, so reverse mode transposes it with f_t; `add_first(a, b, a_dot, t)` adds the
    tangent in a to that tangent t (it chooses the order of the sum, so a caller's bits stay its own)."""

    @jax.custom_jvp
    def fn(a, b):
        return f(a, b)

    @fn.defjvp
    def _(primals, tangents):
        a, b = primals
        a_dot, b_dot = tangents
        out = fn(a, b)
        return out, add_first(a, b, a_dot, linear_call(f, f_t, a, b_dot))

    return fn


def _batched_linear_call(axis_data, args, dims, *, callee, transpose_thunk, num_callee_consts, num_res):
    if all(d is None for d in dims):
        out = linear_call_p.bind(
            *args,
            callee=callee,
            transpose_thunk=transpose_thunk,
            num_callee_consts=num_callee_consts,
            num_res=num_res,
        )
        return out, [None] * len(out)
    n_fixed = num_callee_consts + num_res
    # constants and residuals keep their own batching (under jacfwd the residuals are the unbatched primal values,
    # so the batched map reads them once rather than as broadcast copies); every linear input is batched, so that
    # the transpose's cotangents, batched, match them
    in_batched = [d is not None for d in dims[:n_fixed]] + [True] * (len(args) - n_fixed)
    args = [
        batching.bdim_at_front(x, d, axis_data.size) if batched else x
        for x, d, batched in zip(args, dims, in_batched, strict=True)
    ]
    batched_callee, _ = batching.batch_jaxpr(callee, axis_data, in_batched, instantiate=True)

    @functools.cache
    def batched_transpose():
        transpose, consts = transpose_thunk()
        n_ct = len(transpose.in_avals) - len(consts) - num_res
        flags = [False] * len(consts) + in_batched[num_callee_consts:n_fixed] + [True] * n_ct
        return batching.batch_jaxpr(transpose, axis_data, flags, instantiate=True)[0], consts

    out = linear_call_p.bind(
        *args,
        callee=batched_callee,
        transpose_thunk=batched_transpose,
        num_callee_consts=num_callee_consts,
        num_res=num_res,
    )
    return out, [0] * len(out)


batching.fancy_primitive_batchers.setdefault(linear_call_p, _batched_linear_call)
