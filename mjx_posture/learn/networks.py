"""Modular actor and critic (Flax linen).

Actor (the paper's multi-policy agent):

* one **observer** per observation group (group -> 64 -> 64 -> 64, tanh), concatenated
  (6 x 64 = 384 for the posture task);
* K **sub-policies** (384 -> 256 tanh -> A linear), ``policy_0`` ... ``policy_{K-1}``;
* a **coordinator** (384 -> 256 tanh -> softmax over K; with ``per_muscle_coordination``
  a softmax over K for each of the A outputs) whose weights mix the sub-policy outputs;
* a **PTanh** output layer mapping each mixed output z to [0, 1]:
  ``a = (1 + tanh(k (z - x0) / 2)) / 2``, i.e. sigmoid(k (z - x0)), with per-muscle slope
  ``k = sigmoid(W_k z + b_k) + k_min`` and shift ``x0 = W_x0 z + b_x0`` computed by two
  linear branches, as in the authors' own ``ActionMapper`` (see the paper notes); with
  ``ptanh_state_dependent=False`` k and x0 are free per-muscle parameters instead.

Parameter tree top-level names (a contract other code relies on): ``observer_<group>``,
``policy_<k>``, ``coordinator``, ``ptanh``; the critic's is ``critic``. The observers and
the sub-policies are applied as batched einsums over their stacked parameters (one
kernel per layer instead of one per module), which gives the same values and gradients.
The actor also takes its parameters in that stacked form (:func:`stack_actor`), as the
flat updates hold them, so that no update stacks or pads a weight.

Critic: [obs, action] -> 256 -> 256 -> 256 -> 1 (ReLU).

Every matrix product goes through :func:`dot_general` at ``network.precision``: exact
float32 by default, or TF32 / bfloat16 inputs with float32 accumulation, parameters and
activations (a speed option for large batches on a GPU; see BENCHMARKS.md). With
``network.saved_activations: bfloat16`` (bfloat16 products only) each hidden layer is
:func:`layer`: the bias and activation applied in float32 to the product's bfloat16
output, the result kept in bfloat16 for both the next product and the backward pass.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

from mjx_posture.config import NetworkConfig

_LAX_PRECISION = {"float32": jax.lax.Precision.HIGHEST, "tf32": jax.lax.Precision.HIGH}


def dot_general(precision: str = "float32"):
    """A ``lax.dot_general`` at the network precision: float32 and tf32 set the product's
    precision explicitly (so the process-wide ``matmul_precision`` the physics runs at does
    not decide it); bfloat16 casts both operands, and its bfloat16 product back to float32
    (a GPU accumulates bfloat16 products in float32 either way; CPUs run no bfloat16 dot
    with a float32 result)."""
    if precision == "bfloat16":
        def dg(lhs, rhs, dims, precision=None, preferred_element_type=None):
            return jax.lax.dot_general(lhs.astype(jnp.bfloat16), rhs.astype(jnp.bfloat16),
                                       dims).astype(jnp.float32)
        return dg
    prec = _LAX_PRECISION[precision]

    def dg(lhs, rhs, dims, precision=None, preferred_element_type=None):
        return jax.lax.dot_general(lhs, rhs, dims, precision=prec,
                                   preferred_element_type=preferred_element_type)
    return dg


def _einsum_bf16(spec: str, x, w):
    """The bfloat16 product itself, its bfloat16 output uncast."""
    return jnp.einsum(spec, x.astype(jnp.bfloat16), w.astype(jnp.bfloat16))


def einsum(spec: str, x, w, precision: str = "float32"):
    """``jnp.einsum`` of two operands at the network precision (see :func:`dot_general`)."""
    if precision == "bfloat16":
        return _einsum_bf16(spec, x, w).astype(jnp.float32)
    return jnp.einsum(spec, x, w, precision=_LAX_PRECISION[precision])


ACTIVATIONS = {"tanh": jnp.tanh, "relu": nn.relu}
# Each activation's derivative from its output: what a layer saved in bfloat16 can give.
_FROM_OUTPUT = {"tanh": lambda y: 1.0 - y * y, "relu": lambda y: (y > 0).astype(y.dtype)}


def _bf16_epilogue(name: str):
    """``act(p + b)`` in bfloat16 for a bfloat16 product ``p`` and a float32 bias ``b``:
    computed in float32, only the bfloat16 output kept for the backward pass (an
    optimisation barrier stops XLA keeping the float32 value instead, which its
    excess-precision rule allows), the product's cotangent returned in bfloat16 (its
    transposed products read it so) and the bias's summed in float32."""
    act, deriv = ACTIVATIONS[name], _FROM_OUTPUT[name]

    @jax.custom_vjp
    def f(p, b):
        return act(p.astype(jnp.float32) + b).astype(jnp.bfloat16)

    def fwd(p, b):
        y = f(p, b)
        return y, (jax.lax.optimization_barrier(y), b)

    def bwd(res, g):
        y, b = res
        dz = g.astype(jnp.float32) * deriv(y.astype(jnp.float32))
        return dz.astype(jnp.bfloat16), dz.sum(axis=tuple(range(dz.ndim - b.ndim)))

    f.defvjp(fwd, bwd)
    return f


_EPILOGUES = {name: _bf16_epilogue(name) for name in ACTIVATIONS}


def layer(spec: str, x, w, b, act: str | None, precision: str = "float32",
          saved: str = "float32"):
    """One layer, ``act(einsum(spec, x, w) + b)`` (``act`` None: linear). ``b`` broadcasts
    over the leading axes of the product. With ``saved`` bfloat16 an activated layer is
    the bfloat16 epilogue above (float32 out otherwise)."""
    if saved == "bfloat16" and act is not None:
        return _EPILOGUES[act](_einsum_bf16(spec, x, w), b)
    z = einsum(spec, x, w, precision) + b
    return z if act is None else ACTIVATIONS[act](z)


class MLP(nn.Module):
    sizes: Sequence[int]
    activation: str = "tanh"
    final_activation: bool = True
    precision: str = "float32"
    saved: str = "float32"  # network.saved_activations

    @nn.compact
    def __call__(self, x):
        if self.saved != "float32" and not self.is_initializing():
            params = self.variables["params"]  # nn.Dense's tree, applied through layer()
            for i in range(len(self.sizes)):
                d = params[f"dense_{i}"]
                act = self.activation if i < len(self.sizes) - 1 or self.final_activation else None
                x = layer("...i,ij->...j", x, d["kernel"], d["bias"], act, self.precision, self.saved)
            return x
        act = ACTIVATIONS[self.activation]
        for i, size in enumerate(self.sizes):
            x = nn.Dense(size, dot_general=dot_general(self.precision), name=f"dense_{i}")(x)
            if i < len(self.sizes) - 1 or self.final_activation:
                x = act(x)
        return x


class PTanh(nn.Module):
    """Parameterised tanh to [0, 1] with per-output slope and shift."""

    features: int
    k_min: float = 0.25
    state_dependent: bool = True

    @nn.compact
    def __call__(self, z):
        if self.state_dependent:
            exact = dot_general("float32")  # 22 x 22: nothing to gain below float32
            k = nn.sigmoid(nn.Dense(self.features, dot_general=exact, name="k")(z)) + self.k_min
            x0 = nn.Dense(self.features, dot_general=exact, name="x0")(z)
        else:
            k = nn.sigmoid(self.param("k_logit", nn.initializers.zeros, (self.features,))) + self.k_min
            x0 = self.param("x0", nn.initializers.zeros, (self.features,))
        return 0.5 * (1.0 + jnp.tanh(0.5 * k * (z - x0)))


class ModularActor(nn.Module):
    """The multi-policy actor; ``obs_groups`` maps group name -> slice of the observation."""

    obs_groups: Mapping[str, slice]
    action_size: int
    config: NetworkConfig = NetworkConfig()

    def setup(self):
        c = self.config
        self.observers = {g: MLP(tuple(c.observer_sizes), precision=c.precision, name=f"observer_{g}")
                          for g in self.obs_groups}
        self.policies = [MLP((c.policy_hidden, self.action_size), final_activation=False,
                             precision=c.precision, name=f"policy_{k}") for k in range(c.num_policies)]
        n_out = c.num_policies * (self.action_size if c.per_muscle_coordination else 1)
        self.coordinator = MLP((c.coordinator_hidden, n_out), final_activation=False,
                               precision=c.precision, saved=c.saved_activations, name="coordinator")
        self.ptanh = PTanh(self.action_size, c.ptanh_k_min, c.ptanh_state_dependent, name="ptanh")

    def features(self, obs):
        if self.is_initializing():  # creates each observer's parameters under its name
            return jnp.concatenate([self.observers[g](obs[..., s])
                                    for g, s in self.obs_groups.items()], axis=-1)
        # All observers as one batched MLP: inputs zero-padded to the widest group, and
        # each first-layer kernel padded with zero rows (gradients reach only the real ones).
        layers = self._stacked("observers")
        x = pad_groups(obs, list(self.obs_groups.values()))  # (..., G, width)
        c = self.config
        for i in range(len(c.observer_sizes)):
            d = layers[f"dense_{i}"]
            x = layer("...gi,gij->...gj", x, d["kernel"], d["bias"], "tanh", c.precision,
                      c.saved_activations)
        return x.reshape(x.shape[:-2] + (-1,))  # (..., G * 64), the groups' order

    def policy_outputs(self, h):
        """(..., K, A): every sub-policy's output, as one batched MLP (two einsums)."""
        if self.is_initializing():
            return jnp.stack([p(h) for p in self.policies], axis=-2)
        layers = self._stacked("policies")
        c = self.config
        d0, d1 = layers["dense_0"], layers["dense_1"]
        x = layer("...i,kij->...kj", h, d0["kernel"], d0["bias"], "tanh", c.precision, c.saved_activations)
        return layer("...ki,kij->...kj", x, d1["kernel"], d1["bias"], None, c.precision)

    def _stacked(self, part: str):
        """The observers' or sub-policies' layers stacked as the batched products read them:
        given so (a :func:`stack_actor` tree, as the flat updates hold them), or stacked
        here from the per-module parameters."""
        params = self.variables["params"]
        if part in params:
            return params[part]
        if part == "observers":
            return _stack_observers(params, list(self.obs_groups.items()))
        return _stack_policies(params, self.config.num_policies)

    def weights(self, h):
        """Coordinator weights: (..., K) or, per muscle, (..., K, A); they sum to 1 over K."""
        logits = self.coordinator(h)
        if self.config.per_muscle_coordination:
            logits = logits.reshape(logits.shape[:-1] + (self.config.num_policies, self.action_size))
            return jax.nn.softmax(logits, axis=-2)
        return jax.nn.softmax(logits, axis=-1)

    def __call__(self, obs, return_details: bool = False):
        h = self.features(obs)
        outs = self.policy_outputs(h)  # (..., K, A)
        w = self.weights(h)
        if self.config.per_muscle_coordination:
            z = jnp.sum(w * outs, axis=-2)
        else:
            z = einsum("...k,...ka->...a", w, outs)
        action = self.ptanh(z)
        if return_details:
            return action, dict(weights=w, policy_outputs=outs, mixed=z)
        return action


class Critic(nn.Module):
    """Q(s, a); its parameters live under the top-level name ``critic``."""

    config: NetworkConfig = NetworkConfig()

    @nn.compact
    def __call__(self, obs, action):
        x = jnp.concatenate([obs, action], axis=-1)
        q = MLP(tuple(self.config.critic_sizes) + (1,), activation="relu",
                final_activation=False, precision=self.config.precision,
                saved=self.config.saved_activations, name="critic")(x)
        return q[..., 0]


STACKED = ("observers", "policies")  # the stacked form's names for the batched parts


def pad_groups(obs, slices):
    """(..., G, width): each group's slice of ``obs``, zero-padded to the widest group."""
    width = max(s.stop - s.start for s in slices)
    return jnp.stack([jnp.pad(obs[..., s], [(0, 0)] * (obs.ndim - 1) + [(0, width - (s.stop - s.start))])
                      for s in slices], axis=-2)


def _stack_observers(params: Mapping, obs_groups: Sequence[tuple[str, slice]]) -> dict:
    obs = [params[f"observer_{g}"] for g, _ in obs_groups]
    width = max(s.stop - s.start for _, s in obs_groups)

    def kernel(p, layer):
        k = p[layer]["kernel"]
        return jnp.pad(k, [(0, width - k.shape[0]), (0, 0)]) if layer == "dense_0" else k

    return {layer: {"kernel": jnp.stack([kernel(p, layer) for p in obs]),
                    "bias": jnp.stack([p[layer]["bias"] for p in obs])} for layer in obs[0]}


def _stack_policies(params: Mapping, num_policies: int) -> dict:
    pol = [params[f"policy_{k}"] for k in range(num_policies)]
    return {layer: {leaf: jnp.stack([p[layer][leaf] for p in pol]) for leaf in pol[0][layer]}
            for layer in pol[0]}


def stack_actor(params: Mapping, obs_groups: Sequence[tuple[str, slice]], num_policies: int) -> dict:
    """The actor's parameters in the stacked form: ``observers/dense_i/{kernel, bias}`` with
    the groups on a leading axis (first-layer kernels zero-padded to the widest group's
    width), ``policies/dense_j/...`` with the K sub-policies on a leading axis, and the
    ``coordinator`` and ``ptanh`` as they are. :class:`ModularActor` computes the same
    values from either form; :func:`unstack_actor` inverts this exactly. One agent's
    parameters (no leading axes; vmap it over agents)."""
    rest = {k: v for k, v in params.items() if not k.startswith(("observer_", "policy_"))}
    return {**rest, "observers": _stack_observers(params, obs_groups),
            "policies": _stack_policies(params, num_policies)}


def unstack_actor(stacked: Mapping, obs_groups: Sequence[tuple[str, slice]], num_policies: int) -> dict:
    """The per-module parameter tree (``observer_<group>``, ``policy_<k>``, ...) of a
    :func:`stack_actor` form."""
    out = {k: v for k, v in stacked.items() if k not in STACKED}
    for i, (g, s) in enumerate(obs_groups):
        out[f"observer_{g}"] = {
            layer: {"kernel": p["kernel"][i, :s.stop - s.start] if layer == "dense_0" else p["kernel"][i],
                    "bias": p["bias"][i]} for layer, p in stacked["observers"].items()}
    for k in range(num_policies):
        out[f"policy_{k}"] = {layer: {leaf: v[k] for leaf, v in p.items()}
                              for layer, p in stacked["policies"].items()}
    return out


def actor_part(name: str) -> str:
    """Which trainable part a top-level actor parameter name belongs to."""
    if name.startswith("observer_"):
        return "observers"
    if name.startswith("policy_"):
        return "policies"
    if name in ("coordinator", "ptanh"):
        return name
    raise KeyError(f"unknown actor parameter group {name!r}")


def per_muscle_coordinator(actor: dict, num_policies: int) -> dict:
    """``actor``'s parameters with its coordinator made per-muscle (``per_muscle_coordination``)
    computing the same weights: a coordinator of one weight per sub-policy (its last layer
    K wide) has that layer repeated for each of the A outputs (K x A wide, sub-policy k's
    column at k * A + a), so every muscle's softmax over K is the shared one and the actor's
    action is unchanged. An actor whose coordinator is per-muscle already is returned as
    it is. A is the sub-policies' output width. Both are two-layer MLPs (``dense_1`` their
    output, as :meth:`ModularActor.policy_outputs` reads it). Leaves may carry leading axes
    (agents); the tree is not modified in place."""
    action_size = np.shape(actor["policy_0"]["dense_1"]["bias"])[-1]
    layer = actor["coordinator"]["dense_1"]
    width = np.shape(layer["bias"])[-1]
    if width == num_policies * action_size:
        return actor
    if width != num_policies:
        raise ValueError(f"coordinator: its last layer is {width} wide; a per-muscle one starts "
                         f"from {num_policies} (one weight per sub-policy) or is {num_policies * action_size}")
    wide = {k: np.repeat(np.asarray(v), action_size, axis=-1) for k, v in layer.items()}
    return {**actor, "coordinator": {**actor["coordinator"], "dense_1": wide}}


def num_params(params) -> int:
    return int(sum(x.size for x in jax.tree_util.tree_leaves(params)))
