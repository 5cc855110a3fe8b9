"""The products of the joint tree, the contacts and the implicit step, in the form each
backend runs best.

``einsum`` at float32 is one small ``dot`` per product: the fastest form on a CPU, but
on a GPU every such dot of a batch of tiny matrices is a cuBLAS call of its own, and the
joint tree's pipeline launched 31 of them per physics step (153 kernels in all on an
H100). Elsewhere than on a CPU the same products are traced as elementwise products and
sums, which XLA fuses with their neighbours (90 kernels per physics step; BENCHMARKS.md,
``benchmarks/kernel_count.py``). The form is picked when a function is traced
(:func:`contractions`); ``jax.lax.platform_dependent`` would keep both forms in every
program and doubled the CPU compile.
"""

from __future__ import annotations

import contextlib

import jax
import jax.numpy as jnp
import numpy as np

CONTRACTION_FORMS = ("auto", "einsum", "unrolled")
_form = "auto"


@contextlib.contextmanager
def contractions(form: str):
    """Trace the tree's contractions in ``form`` inside the block: ``einsum`` (XLA's
    dot), ``unrolled`` (elementwise, :func:`unrolled_contract`) or ``auto``, the default:
    einsum where JAX's default backend is a CPU, unrolled elsewhere. The form is read
    when a function is traced, so a function jitted before keeps its own (for a program
    compiled for another platform than the default one, e.g. a GPU kernel count from a
    CPU host)."""
    global _form
    if form not in CONTRACTION_FORMS:
        raise ValueError(f"contractions: form must be one of {list(CONTRACTION_FORMS)} (got {form!r})")
    before, _form = _form, form
    try:
        yield
    finally:
        _form = before


def contract(spec, *operands):
    """``einsum(spec, *operands)`` at float32 in the form :func:`contractions` picks at
    trace time: :func:`einsum_highest` (XLA's dot) or :func:`unrolled_contract`."""
    return (einsum_highest if traced_form() == "einsum" else unrolled_contract)(spec, *operands)


def traced_form() -> str:
    """The form a function traced now gets: ``einsum`` or ``unrolled`` (``auto`` resolved)."""
    return _form if _form != "auto" else ("einsum" if jax.default_backend() == "cpu" else "unrolled")


# Longer sums run as one broadcast product and sum, except with the quaternion tensors.
UNROLL_MAX = 6


def _broadcast_contract(ins, out, summed, sizes, operands):
    """The same contraction as one broadcast product reduced over the summed axes (a
    single reduction kernel), for sums too long to unroll. The summed axes sit where the
    largest array operand has them, so that it is read in its own layout (a transpose
    would be a kernel of its own on a GPU)."""
    arrays = [(np.size(o), letters) for letters, o in zip(ins, operands)
              if not isinstance(o, np.ndarray)]
    big = max(arrays)[1] if arrays else ins[0]
    order = list(out)
    for c in [c for c in big if c in summed] + [c for c in summed if c not in big]:
        before = [x for x in big[:big.index(c)] if x in order] if c in big else order
        order.insert(order.index(before[-1]) + 1 if before else 0, c)
    prod = None
    for letters, op in zip(ins, operands):
        lead = np.ndim(op) - len(letters)
        present = sorted(letters, key=order.index)
        x = jnp.moveaxis(jnp.asarray(op), [lead + letters.index(c) for c in present],
                         range(lead, lead + len(present)))
        x = x.reshape(x.shape[:lead] + tuple(sizes[c] if c in letters else 1 for c in order))
        prod = x if prod is None else prod * x
    first = prod.ndim - len(order)
    return jnp.sum(prod, axis=tuple(first + order.index(c) for c in summed))


def einsum_highest(spec, *operands):
    return jnp.einsum(spec, *operands, precision=jax.lax.Precision.HIGHEST)


def unrolled_contract(spec, *operands):
    """``einsum(spec, *operands)`` as a sum of broadcast elementwise products, one per
    combination of the contracted indices, for sums of up to ``UNROLL_MAX`` terms and
    the quaternion tensors' (terms where the constant tensor is zero left out); longer
    sums (over the bodies, dofs, tendons or segments) as one broadcast product and
    reduction. ``...`` stands for leading axes, broadcast together and leading the
    output."""
    ins, out = spec.replace("...", "").split("->")
    ins = ins.split(",")
    sizes = {}
    for letters, op in zip(ins, operands):
        for axis, c in zip(range(np.ndim(op) - len(letters), np.ndim(op)), letters):
            sizes[c] = op.shape[axis]
    summed = sorted({c for letters in ins for c in letters} - set(out))
    tensor_const = any(isinstance(o, np.ndarray) and o.ndim > 2 for o in operands)
    if not tensor_const and np.prod([sizes[c] for c in summed]) > UNROLL_MAX:
        return _broadcast_contract(ins, out, summed, sizes, operands)
    total = None
    for combo in np.ndindex(*(sizes[c] for c in summed)):
        at = dict(zip(summed, combo))
        term, skip = None, False
        for letters, op in zip(ins, operands):
            lead = np.ndim(op) - len(letters)
            index = (Ellipsis,) + tuple(at.get(c, slice(None)) for c in letters)
            part = op[index]
            if isinstance(op, np.ndarray) and not np.any(part):
                skip = True
                break
            free = [c for c in letters if c not in at]
            # The free named axes, moved into the output's order, size 1 where absent.
            part = jnp.moveaxis(jnp.asarray(part), range(lead, lead + len(free)),
                                [lead + sorted(free, key=out.index).index(c) for c in free])
            shape = list(np.shape(part)[:lead]) + [sizes[c] if c in free else 1 for c in out]
            part = part.reshape(shape)
            term = part if term is None else term * part
        if not skip:
            total = term if total is None else total + term
    if total is None:  # every term zero
        lead = np.broadcast_shapes(*(np.shape(o)[:np.ndim(o) - len(letters)]
                                     for letters, o in zip(ins, operands)))
        return jnp.zeros(lead + tuple(sizes[c] for c in out), jnp.result_type(*operands))
    return total  # every output axis has its full size from the operand that carries it


def cross(a, b):
    """Cross products over the last axis (broadcast): ``jnp.cross``'s arithmetic, its
    components stacked in place (``jnp.cross`` stacks them first and transposes, a
    kernel of its own on a GPU)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return jnp.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], -1)
