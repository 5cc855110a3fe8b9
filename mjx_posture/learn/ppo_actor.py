"""The paper's modular actor as the policy of Brax's PPO (a PPO config's ``actor`` section).

DDPG moves the actor along its critic's action gradient, and on this task that gradient
carries no signal (RESULTS.md, ``mjx_posture.critic_check``). PPO needs no action gradient:
it weights the log-likelihood of the actions it tried by their advantages, so its critic
only has to rank states, the thing a TD critic here does well. This module gives Brax's
``ppo.train`` a ``network_factory`` whose policy is our :class:`ModularActor` (6 observers,
8 sub-policies, the coordinator, PTanh): the mean excitation is the actor's output and the
exploration is a Gaussian around it with one learned standard deviation per muscle,
in excitation units. The value network is Brax's MLP.

    actor:
      init_from: pretrained:clone_es   # or RUN_DIR:CHECKPOINT (its first seed), or '' (fresh)
      train: [observers, policies, coordinator, ptanh]   # as es --train names them
      init_std: 0.04                   # exploration, excitation units (DDPG's noise_sigma)
      learn_std: true
      value_warmup_steps: 0            # env steps that fit the value before the actor moves

* **Everything is in the policy parameters**, the untrained parts and the source's
  observation normaliser too, behind ``stop_gradient``: Adam's step on a zero gradient is
  exactly zero, so they stay bit-identical, and ``ppo_params.pkl`` alone is the policy
  (the ``init_from`` source is read once, at the start).
* **The normaliser.** A warm start keeps its source's (frozen, like the anchored DDPG's):
  Brax's running normaliser must then be off (``ppo.normalize_observations: false``). A
  fresh actor (``init_from: ''``) uses Brax's running normaliser instead, which must be on.
  The value network sees the same normalised observation as the actor.
* **Actions.** Brax's action is ``2 u - 1`` for excitation ``u``
  (:func:`mjx_posture.learn.brax_env.excitation` inverts it); the env clips sampled
  excitations to [0, 1]. The deterministic policy (evaluation) is the actor's own output.
* **Value warm-up.** A warm-started actor is already good and a fresh value network is
  not: its advantages are noise, and PPO would follow them away from the clone. With
  ``value_warmup_steps > 0`` a first ``ppo.train`` call fits only the value (the policy's
  gradient is stopped), and a second continues from its parameters with the actor
  learning.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import jax
import jax.numpy as jnp

from mjx_posture.config import ACTOR_PARTS
from mjx_posture.learn import treepaths
from mjx_posture.sim.env import ACTION_SIZE
from mjx_posture.sim.observation import OBS_GROUPS, OBS_SIZE

KEYS = ("init_from", "train", "init_std", "learn_std", "value_warmup_steps")
# The ``network`` keys an ``actor`` config still takes: the value network's.
VALUE_KEYS = ("value_hidden_layer_sizes",)
MIN_STD = 1e-3  # excitation units: the exploration never collapses to a point


@dataclasses.dataclass(frozen=True)
class ActorSpec:
    init_from: str = "pretrained:clone_es"
    train: tuple = ACTOR_PARTS
    init_std: float = 0.04
    learn_std: bool = True
    value_warmup_steps: int = 0


def spec_of(section: dict | None) -> ActorSpec | None:
    """The ``actor`` section as an :class:`ActorSpec` (None when absent or empty), every
    key and value checked."""
    if not section:
        return None
    bad = sorted(set(section) - set(KEYS))
    if bad:
        raise ValueError(f"config section 'actor': unknown key(s) {bad}; allowed: {', '.join(KEYS)}")
    s = dict(section)
    if "train" in s:
        t = s["train"]
        s["train"] = tuple([t] if isinstance(t, str) else t)
        if not s["train"]:
            raise ValueError(f"actor.train: empty; name parts ({', '.join(ACTOR_PARTS)}), modules or layers")
    if "init_std" in s and not (isinstance(s["init_std"], (int, float)) and MIN_STD < float(s["init_std"]) <= 1):
        raise ValueError(f"actor.init_std: {s['init_std']!r}; allowed: a number in ({MIN_STD}, 1] "
                         "(excitation units)")
    if "value_warmup_steps" in s:
        if not isinstance(s["value_warmup_steps"], int) or s["value_warmup_steps"] < 0:
            raise ValueError(f"actor.value_warmup_steps: {s['value_warmup_steps']!r}; allowed: an integer >= 0")
    if "learn_std" in s and not isinstance(s["learn_std"], bool):
        raise ValueError(f"actor.learn_std: {s['learn_std']!r}; allowed: true or false")
    if "init_from" in s and not isinstance(s["init_from"], str):
        raise ValueError(f"actor.init_from: {s['init_from']!r}; allowed: pretrained[:NAME], RUN_DIR:CHECKPOINT or ''")
    return ActorSpec(**s)


def check_config(spec: ActorSpec, network: dict, ppo: dict) -> None:
    """The ``network`` and ``ppo`` settings that an ``actor`` section rules out."""
    bad = sorted(set(network) - set(VALUE_KEYS))
    if bad:
        raise ValueError(f"config section 'network': {bad} do not apply with an 'actor' section (the "
                         f"policy is the paper's actor); allowed: {', '.join(VALUE_KEYS)}")
    norm = bool(ppo.get("normalize_observations", False))
    if spec.init_from and norm:
        raise ValueError("ppo.normalize_observations: must be false with actor.init_from (the actor "
                         "keeps its source's normaliser)")
    if not spec.init_from and not norm:
        raise ValueError("ppo.normalize_observations: must be true with actor.init_from: '' (a fresh "
                         "actor needs Brax's running normaliser)")


def _modules(net_cfg):
    from mjx_posture.learn.networks import ModularActor

    return ModularActor(dict(OBS_GROUPS), ACTION_SIZE, net_cfg)


def network_config(d: dict | None):
    """A :class:`NetworkConfig` from its plain dict (``ppo.json`` keeps it)."""
    from mjx_posture import config as cfgmod

    return cfgmod.replace(cfgmod.NetworkConfig(), **(d or {}))


def start(spec: ActorSpec, seed: int):
    """(NetworkConfig, the policy parameters to start from): the ``init_from`` source's
    actor and normaliser, or a fresh actor with a unit normaliser."""
    from mjx_posture import config as cfgmod
    from mjx_posture.learn.actor_controller import ActorController
    from mjx_posture.learn.ddpg import Normalizer

    if spec.init_from:  # the source's first row, with spec.train's names checked
        ctrl, cfg, _ = ActorController.load(spec.init_from, spec.train)
        net, actor, norm = cfg.network, ctrl.actor(ctrl.init()), ctrl.norm
    else:
        net = cfgmod.NetworkConfig()
        actor = _modules(net).init(jax.random.PRNGKey(seed), jnp.zeros((OBS_SIZE,)))["params"]
        norm = Normalizer.create(OBS_SIZE)
        _trained(spec.train, actor)  # names checked before any compile
    log_std = jnp.full((ACTION_SIZE,), math.log(spec.init_std - MIN_STD), jnp.float32)
    return net, dict(actor=actor, norm=dict(mean=norm.mean, var=norm.var, count=norm.count),
                     log_std=log_std)


def _trained(train: Sequence[str], actor) -> dict:
    """{path: whether ``train`` names it} over the actor's leaves (the names of
    :class:`~mjx_posture.learn.actor_controller.ActorController`)."""
    from mjx_posture.learn.actor_controller import ActorController

    ctrl = ActorController(None, actor, None, train)  # raises naming the allowed entries
    searched = {treepaths.split(k) for k in ctrl.searched}
    return {p: p in searched for p in treepaths.flatten(actor)}


def make_factory(spec: ActorSpec, net_cfg, start_params: dict, network: dict, frozen_policy: bool = False):
    """Brax's ``network_factory`` for ``ppo.train``: the paper's actor as the policy (with
    everything ``spec.train`` leaves out, the normaliser and, with ``frozen_policy``, the
    whole policy behind ``stop_gradient``), Brax's MLP as the value."""
    from brax.training import networks as brax_networks
    from brax.training.agents.ppo import networks as ppo_networks
    from brax.training.distribution import NormalDistribution

    from mjx_posture.learn.ddpg import Normalizer

    actor_module = _modules(net_cfg)
    trained = _trained(spec.train, start_params["actor"])
    value_sizes = tuple(network.get("value_hidden_layer_sizes", (256,) * 5))

    def _norm(p):
        n = jax.lax.stop_gradient(p["norm"])
        return Normalizer(n["mean"], n["var"], n["count"])

    def factory(observation_size, action_size, preprocess_observations_fn):
        del observation_size

        def features(processor_params, norm, obs):
            x = preprocess_observations_fn(obs, processor_params)
            return norm(x) if net_cfg.normalize_obs else x

        def policy_apply(processor_params, params, obs):
            if frozen_policy:
                params = jax.lax.stop_gradient(params)
            leaves = treepaths.flatten(params["actor"])
            actor = treepaths.nest({p: v if trained[p] else jax.lax.stop_gradient(v) for p, v in leaves.items()})
            u = actor_module.apply({"params": actor}, features(processor_params, _norm(params), obs))
            log_std = params["log_std"] if spec.learn_std else jax.lax.stop_gradient(params["log_std"])
            std = jnp.broadcast_to(jnp.exp(log_std) + MIN_STD, u.shape)
            return 2.0 * u - 1.0, 2.0 * std  # Brax's action 2u - 1: its scale doubles too

        policy = brax_networks.FeedForwardNetwork(init=lambda key: start_params, apply=policy_apply)
        fixed_norm = Normalizer(**start_params["norm"])
        value = brax_networks.make_value_network(
            OBS_SIZE,
            preprocess_observations_fn=lambda obs, pp: features(pp, fixed_norm, obs),
            hidden_layer_sizes=value_sizes)
        return ppo_networks.PPONetworks(policy_network=policy, value_network=value,
                                        parametric_action_distribution=NormalDistribution(action_size))

    return factory

