"""How a gradient update holds the networks: as their trees, or one vector per network.

Adam, the freezing masks and the soft target updates are elementwise. On the paper's
networks (76 actor and 8 critic leaves) they compile to a few small kernels per leaf per
update (482 fusions and 160 copies per update in the CPU program), where a GPU update is
expected to be bound by kernel launches rather than arithmetic (BENCHMARKS.md, "Gradient
updates"). With ``ddpg.flat_updates`` the updates of one
:meth:`~mjx_posture.learn.ddpg.DDPG.update_many` run on one vector per network
(parameters, targets and Adam's moments; 249 fusions and 3 copies): each
elementwise step is one kernel over the vector, the networks read it through one split
and their gradients come back through one concatenate.

Either way the :class:`~mjx_posture.learn.ddpg.TrainState` between calls is a tree of
named arrays, so checkpoints and every reader of ``ts.actor`` are unchanged. Inside a
training chunk the state stays in the vectors from one control step to the next
(:meth:`~mjx_posture.learn.ddpg.DDPG.to_layout`): joining the trees into them and splitting
them back at every step cost some 360 kernels per control step of issue 10's chunk
compiled for a GPU (BENCHMARKS.md). The two
layouts compute the same arithmetic and agree to float32 rounding (XLA fuses and orders
the two programs differently; a test bounds the difference).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct


class TreeLayout:
    """The networks as their parameter trees (``ddpg.flat_updates: false``)."""

    def __init__(self, params):
        self.treedef = jax.tree_util.tree_structure(params)

    def ravel(self, tree):
        return tree

    def unravel(self, x):
        return x

    def view(self, x):
        """What the network reads (the tree, or a layout's own form of it)."""
        return self.unravel(x)

    def mask(self, mask_tree):
        """A per-leaf tree of bool scalars in this layout's form."""
        return mask_tree

    def uniform_mask(self, on):
        """``on`` (a bool scalar) for every parameter, in this layout's form."""
        return jax.tree_util.tree_unflatten(self.treedef, [on] * self.treedef.num_leaves)

    def is_tree(self, x) -> bool:
        return jax.tree_util.tree_structure(x) == self.treedef

    def is_params(self, x) -> bool:
        """Whether ``x`` is a parameter-shaped part of a state in this layout's form."""
        return self.is_tree(x)

    def ravel_opt(self, state):
        """An optimizer state over the tree as the same optimizer's state in this layout."""
        return jax.tree_util.tree_map(lambda x: self.ravel(x) if self.is_tree(x) else x,
                                      state, is_leaf=self.is_tree)

    def unravel_opt(self, state):
        return jax.tree_util.tree_map(lambda x: self.unravel(x) if self.is_params(x) else x,
                                      state, is_leaf=self.is_params)

    def keep_frozen(self, new, old, mask):
        """``new`` where ``mask`` (this layout's form) is on, else ``old``, exactly."""
        return jax.tree_util.tree_map(lambda m, n, o: jnp.where(m, n, o), mask, new, old)

    def keep_frozen_opt(self, new_state, old_state, mask, on=None):
        """:meth:`keep_frozen` on every part of an optimizer state shaped like the params
        (Adam's moments); scalars such as Adam's step count follow the new state, or with
        ``on`` (a bool scalar), the new state where it is on and the old one elsewhere."""
        def keep(n, o):
            if self.is_params(n):
                return self.keep_frozen(n, o, mask)
            return n if on is None else jnp.where(on, n, o)

        return jax.tree_util.tree_map(keep, new_state, old_state, is_leaf=self.is_params)


def _index_dtype(leaves: int):
    return np.uint8 if leaves < 256 else np.int32


class Layout(TreeLayout):
    """The networks as one vector each, leaves in flatten order (``ddpg.flat_updates``).
    ``form``: the tree whose leaves the vector holds, if not the parameter tree itself
    (:class:`StackedLayout`); :meth:`view` gives it back."""

    def __init__(self, params, form=None):
        super().__init__(params)
        leaves, self.form_def = jax.tree_util.tree_flatten(params if form is None else form)
        self.shapes = [tuple(x.shape) for x in leaves]
        self.sizes = [math.prod(s) for s in self.shapes]
        self.size = sum(self.sizes)
        # element -> leaf index, for the masks: one gather from the per-leaf table (a
        # concatenate of broadcasts would be a kernel per leaf)
        self._leaf_of = np.repeat(np.arange(len(self.sizes), dtype=_index_dtype(len(self.sizes))),
                                  self.sizes)

    def ravel(self, tree) -> jax.Array:
        if self.is_params(tree):  # already this layout's vector
            return tree
        return jnp.concatenate([jnp.ravel(x) for x in jax.tree_util.tree_leaves(tree)])

    def view(self, flat):
        """The vector as the tree of its form; anything else (a tree) as it is."""
        if not self.is_params(flat):
            return flat
        # lax.split, whose transpose is one concatenate (gradients through slices would be
        # a pad of the whole vector per leaf, summed).
        parts = jax.lax.split(flat, self.sizes)
        return jax.tree_util.tree_unflatten(
            self.form_def, [x.reshape(shape) for x, shape in zip(parts, self.shapes)])

    def unravel(self, flat: jax.Array):
        return self.view(flat)

    def mask(self, mask_tree) -> jax.Array:
        return jnp.stack(jax.tree_util.tree_leaves(mask_tree))[self._leaf_of]

    def uniform_mask(self, on):
        return on  # broadcast by jnp.where

    def is_params(self, x) -> bool:
        return isinstance(x, jax.Array) and x.shape == (self.size,)


class StackedLayout(Layout):
    """The modular actor as one vector in the form its batched products read
    (:func:`~mjx_posture.learn.networks.stack_actor`: the observers' and the sub-policies'
    layers stacked, the observers' first kernels zero-padded), so that an update hands the
    network its weights as slices of the vector, with no stack or pad of its own. The
    padding rows get zero gradients, so they stay zero and change nothing.

    ``stack(tree)`` and ``unstack(stacked)`` convert between the parameter tree and that
    form; the vector's elements follow the stacked form's leaves in flatten order."""

    def __init__(self, params, stack, unstack):
        self.stack, self.unstack = stack, unstack
        leaves, treedef = jax.tree_util.tree_flatten(params)
        # Each element's leaf of the tree, for the masks: leaf i's elements marked i + 1
        # and put in the stacked form, where the padding reads 0 and takes the leaf of the
        # real element before it (the last row of the same group's kernel).
        marks = [np.full(x.shape, i + 1, np.int32) for i, x in enumerate(leaves)]
        with jax.ensure_compile_time_eval():
            form = stack(jax.tree_util.tree_unflatten(treedef, marks))
        super().__init__(params, form)
        mark = np.concatenate([np.ravel(np.asarray(x)) for x in jax.tree_util.tree_leaves(form)])
        last_real = np.maximum.accumulate(np.where(mark > 0, np.arange(mark.size), 0))
        self._leaf_of = (mark[last_real] - 1).astype(_index_dtype(len(leaves)))

    def ravel(self, tree) -> jax.Array:
        return super().ravel(tree if self.is_params(tree) else self.stack(tree))

    def unravel(self, flat: jax.Array):
        return self.unstack(self.view(flat))


def layouts(flat: bool, actor_params, critic_params, stack=None, unstack=None):
    """(actor layout, critic layout) for parameter trees (or their shapes); with ``flat``
    and ``stack``/``unstack`` (the actor's stacked form), the actor's vector is in that form."""
    if not flat:
        return TreeLayout(actor_params), TreeLayout(critic_params)
    actor = Layout(actor_params) if stack is None else StackedLayout(actor_params, stack, unstack)
    return actor, Layout(critic_params)


@struct.dataclass
class UpdateState:
    """What a gradient update changes, in a layout's form (see the module doc)."""

    actor: jax.Array
    critic: jax.Array
    actor_target: jax.Array
    critic_target: jax.Array
    actor_opt: optax.OptState
    critic_opt: optax.OptState
    updates: jax.Array

    @staticmethod
    def of(ts, actor: TreeLayout, critic: TreeLayout) -> "UpdateState":
        return UpdateState(actor.ravel(ts.actor), critic.ravel(ts.critic), actor.ravel(ts.actor_target),
                           critic.ravel(ts.critic_target), actor.ravel_opt(ts.actor_opt),
                           critic.ravel_opt(ts.critic_opt), ts.updates)

    def fields(self, ts):
        """``ts`` holding this state's networks, targets and moments as they are, in the
        layout's form (:meth:`~mjx_posture.learn.ddpg.DDPG.to_layout`)."""
        return ts.replace(actor=self.actor, critic=self.critic, actor_target=self.actor_target,
                          critic_target=self.critic_target, actor_opt=self.actor_opt,
                          critic_opt=self.critic_opt, updates=self.updates)

    def into(self, ts, actor: TreeLayout, critic: TreeLayout):
        """``ts`` with this state's networks, targets, moments and count, as trees."""
        return ts.replace(actor=actor.unravel(self.actor), critic=critic.unravel(self.critic),
                          actor_target=actor.unravel(self.actor_target),
                          critic_target=critic.unravel(self.critic_target),
                          actor_opt=actor.unravel_opt(self.actor_opt),
                          critic_opt=critic.unravel_opt(self.critic_opt), updates=self.updates)
