"""Brax's PPO on the standing task: ``python -m mjx_posture.ppo`` (optional extra ``brax``).

    python -m mjx_posture.ppo [--config default] [--set ppo.num_timesteps=20000000 ...]
                              [--seed 0] [--out runs/ppo] [--resume]

A peer learner for our DDPG: ``brax.training.agents.ppo.train`` on
:class:`mjx_posture.learn.brax_env.BraxPostureEnv`, with the paper's reward and observation.
The config (YAML; ``configs/ppo/default.yaml`` is the GPU recipe) has up to four sections:
``env`` (:func:`mjx_posture.sim.env.make_env` overrides), ``network`` (arguments of Brax's
``make_ppo_networks``), ``ppo`` (arguments of ``ppo.train``) and ``actor``, which makes the
policy the paper's modular actor (:mod:`mjx_posture.learn.ppo_actor`,
``configs/ppo/actor_from_clone.yaml``); an unknown key is an error naming the allowed ones.

Outputs in ``--out``: ``ppo.json`` (the resolved config and seed), ``progress.csv``
(Brax's evaluation at each of ``num_evals`` points: return, standing seconds, falls and
broken episodes per episode) and ``ppo_params.pkl`` (normaliser, policy and value
parameters, rewritten atomically at each evaluation point, before Brax evaluates them).
``--resume`` restarts from the saved parameters for the steps that remain (Brax restores
parameters, not its optimiser state). A run killed while Brax evaluated has saved
parameters without their row; with ``num_evals`` >= 2 the resumed call's first
evaluation, of those parameters, fills it in. ``python -m mjx_posture.evaluate --run OUT``
runs the paper's protocols on the deterministic policy.
"""

from __future__ import annotations

import argparse
import contextlib
import inspect
import json
import os
import pickle
import sys
import time
from pathlib import Path

import yaml

from mjx_posture.csvlog import CsvLog

SECTIONS = ("env", "network", "ppo", "actor")
CSV_FIELDS = ("env_steps", "wall_s", "episode_reward", "episode_standing_s", "episode_fell",
              "episode_broken", "episode_length", "sps")
PARAMS = "ppo_params.pkl"
PMAP_AXIS = "i"  # brax.training.agents.ppo.train._PMAP_AXIS_NAME (private; checked in the tests)


@contextlib.contextmanager
def _brax_on_new_jax():
    """Brax 0.14 calls ``jax.device_put_replicated``, which JAX 0.10 removed
    (google/brax#671, open). While Brax trains, provide JAX's documented drop-in
    replacement (a leading device axis, sharded over a mesh of the devices); nothing is
    changed where JAX still has the function.

    The mesh axis is named as Brax's ``pmap`` axis: a ``pmap``'s outputs are sharded over
    a mesh named after its ``axis_name``, so the training state Brax puts on the devices
    is sharded as the training epoch returns it, and the epoch's second call finds its
    first compilation. Under another name the epoch compiled twice and Brax's evaluation
    four times (a CPU run of 4 epochs: 75 s against 40 s)."""
    import jax

    try:
        jax.device_put_replicated
        yield
        return
    except AttributeError:
        pass

    def device_put_replicated(x, devices):
        import jax.numpy as jnp
        import numpy as np
        from jax.sharding import Mesh, NamedSharding, PartitionSpec

        sharding = NamedSharding(Mesh(np.array(devices), (PMAP_AXIS,)), PartitionSpec(PMAP_AXIS))
        return jax.tree_util.tree_map(
            lambda y: jax.device_put(jnp.stack([y] * len(devices)), sharding), x)

    jax.device_put_replicated = device_put_replicated
    try:
        yield
    finally:
        del jax.device_put_replicated


def _brax():
    try:
        from brax.training.agents.ppo import networks as ppo_networks
        from brax.training.agents.ppo import train as ppo_train
    except ImportError as e:
        raise SystemExit("mjx_posture.learn.ppo needs Brax: pip install 'mjx_posture[brax]'") from e
    return ppo_train, ppo_networks


def _shipped_dir() -> Path:
    from mjx_posture.config import BUILTIN_CONFIGS

    return BUILTIN_CONFIGS / "ppo"


def _shipped_names() -> list[str]:
    return sorted(p.stem for p in _shipped_dir().glob("*.yaml"))


def config_path(path) -> Path:
    """``path`` if it is a file, else the shipped PPO config of that name
    (``configs/ppo/NAME.yaml``); a ConfigError names the shipped ones otherwise."""
    if Path(path).is_file():
        return Path(path)
    shipped = _shipped_dir() / (Path(path).stem + ".yaml")
    if shipped.is_file():
        return shipped
    from mjx_posture.config import ConfigError

    raise ConfigError(f"--config {str(path)!r}: no such file; built-in PPO configs: {', '.join(_shipped_names())}")


def _merge_sections(base: dict, child: dict, where: str) -> dict:
    """``child``'s sections onto ``base``'s, key by key; a section's values replace the base's."""
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
    for section, values in child.items():
        if isinstance(values, dict) and isinstance(out.get(section), dict):
            out[section].update(values)
        else:
            out[section] = values
    return out


def read_config(path) -> dict:
    """The config file's sections as written, merged onto its ``base:`` chain (no checks:
    :func:`load_config` checks them; this needs no Brax)."""
    from mjx_posture import config_io

    try:
        return config_io.read_with_base(config_path(path), config_path, _merge_sections, _shipped_names,
                                        what=f"sections ({', '.join(SECTIONS)})")
    except ValueError as e:
        raise SystemExit(str(e)) from None


def load_config(path, overrides=()) -> dict:
    """The config as a dict of the four sections, with ``--set`` overrides applied and
    every key checked against the function it is passed to. A file may start from
    another with ``base: NAME`` (a file beside it or a shipped PPO config) and state only
    its change: each section merges key by key into the base's (``ppo.json`` keeps the
    whole result)."""
    cfg = read_config(path)
    bad = sorted(set(cfg) - set(SECTIONS))
    if bad:
        raise SystemExit(f"{path}: unknown section(s) {bad}; allowed: {', '.join(SECTIONS)}")
    cfg = {s: dict(cfg.get(s) or {}) for s in SECTIONS}
    for item in overrides:
        key, sep, value = item.partition("=")
        section, dot, name = key.partition(".")
        if not sep or not dot or section not in SECTIONS:
            raise SystemExit(f"--set {item!r}: expected SECTION.KEY=VALUE, SECTION one of {', '.join(SECTIONS)}")
        cfg[section][name] = yaml.safe_load(value)
    ppo_train, ppo_networks = _brax()
    from mjx_posture.config import EnvConfig

    from mjx_posture.learn import ppo_actor

    allowed = dict(env=set(EnvConfig.__dataclass_fields__), actor=set(ppo_actor.KEYS),
                   network=set(inspect.signature(ppo_networks.make_ppo_networks).parameters)
                   - {"observation_size", "action_size", "preprocess_observations_fn"},
                   ppo=set(inspect.signature(ppo_train.train).parameters)
                   - {"environment", "network_factory", "progress_fn", "policy_params_fn",
                      "seed", "restore_params", "eval_env"})
    try:
        spec = ppo_actor.spec_of(cfg["actor"])
        if spec is not None:
            ppo_actor.check_config(spec, cfg["network"], cfg["ppo"])
    except ValueError as e:
        raise SystemExit(str(e)) from None
    for s in SECTIONS:
        bad = sorted(set(cfg[s]) - allowed[s])
        if bad:
            raise SystemExit(f"config section {s!r}: unknown key(s) {bad}; allowed: {', '.join(sorted(allowed[s]))}")
    for k in ("num_timesteps", "num_envs", "batch_size", "episode_length", "num_evals"):
        if k in cfg["ppo"]:
            cfg["ppo"][k] = int(cfg["ppo"][k])
    return cfg


def network_factory(network: dict):
    """Brax's ``network_factory`` with the config's ``network`` arguments."""
    import functools

    _, ppo_networks = _brax()
    kw = dict(network)
    for k in ("policy_hidden_layer_sizes", "value_hidden_layer_sizes"):
        if k in kw:
            kw[k] = tuple(kw[k])
    return functools.partial(ppo_networks.make_ppo_networks, **kw)


def make_networks(cfg: dict, actor=None):
    """The PPO networks of a resolved config, as ``ppo.train`` built them; a config with
    an ``actor`` section needs ``actor`` = (NetworkConfig, policy parameters)."""
    from brax.training import types
    from brax.training.acme import running_statistics

    from mjx_posture.sim.env import ACTION_SIZE
    from mjx_posture.sim.observation import OBS_SIZE

    pre = (running_statistics.normalize if cfg["ppo"].get("normalize_observations", False)
           else types.identity_observation_preprocessor)
    return factory_of(cfg, actor)(OBS_SIZE, ACTION_SIZE, preprocess_observations_fn=pre)


def factory_of(cfg: dict, actor=None, frozen_policy: bool = False):
    """``ppo.train``'s ``network_factory`` for a config: Brax's MLPs, or the paper's actor
    (:mod:`mjx_posture.learn.ppo_actor`) where the config has an ``actor`` section."""
    from mjx_posture.learn import ppo_actor

    spec = ppo_actor.spec_of(cfg.get("actor"))
    if spec is None:
        return network_factory(cfg["network"])
    net_cfg, params = actor
    return ppo_actor.make_factory(spec, net_cfg, params, cfg["network"], frozen_policy)


class BraxPolicy:
    """A trained PPO policy behind the agents' interface ``policy(params, norm, obs)``
    (deterministic: the mode of its action distribution), so :class:`Evaluator` runs it. Its
    params are Brax's (normaliser, policy) pair; ``norm`` is ignored."""

    def __init__(self, cfg: dict, actor=None):
        _, ppo_networks = _brax()
        self.make_policy = ppo_networks.make_inference_fn(make_networks(cfg, actor))

    def policy(self, params, norm, obs, details: bool = False):
        import jax

        from mjx_posture.learn.brax_env import excitation

        a, _ = self.make_policy(params, deterministic=True)(obs, jax.random.PRNGKey(0))
        u = excitation(a)
        return (u, {}) if details else u


def env_config(cfg: dict):
    """The :class:`EnvConfig` a PPO config trains on (its ``env`` overrides applied)."""
    from mjx_posture import config as cfgmod

    return cfgmod.replace(cfgmod.EnvConfig(), **cfg["env"])


def load_policy(run: Path):
    """(BraxPolicy, (normaliser, policy) params, ppo.json's content) of a PPO run."""
    meta = json.loads((Path(run) / "ppo.json").read_text())
    with (Path(run) / PARAMS).open("rb") as f:
        saved = pickle.load(f)
    actor = None
    if "actor_network" in meta:  # the paper's actor (ppo_actor): its parameters are the policy's
        from mjx_posture.learn.ppo_actor import network_config

        actor = (network_config(meta["actor_network"]), saved["params"][1])
    return BraxPolicy(meta["config"], actor), tuple(saved["params"][:2]), meta


def _save_params(out: Path, params, step: int):
    import jax
    import numpy as np

    tmp = out / f".{PARAMS}.tmp"
    with tmp.open("wb") as f:
        pickle.dump(dict(params=jax.tree_util.tree_map(np.asarray, params), env_steps=step), f)
    os.replace(tmp, out / PARAMS)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog="python -m mjx_posture.ppo", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", default="default",
                    help="a YAML file, or a built-in PPO config's name (configs/ppo/; default: default)")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("runs/ppo"))
    ap.add_argument("--resume", action="store_true", help=f"continue from {PARAMS}")
    return ap.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    cfg = load_config(args.config, args.set)
    ppo_train, _ = _brax()
    from mjx_posture.learn.brax_env import BraxPostureEnv
    from mjx_posture.config import ConfigError

    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    total = int(cfg["ppo"].get("num_timesteps", 0))
    restore, done_steps = None, 0
    if args.resume:
        if not (out / PARAMS).is_file():
            raise SystemExit(f"--resume: no {PARAMS} in {out}")
        with (out / PARAMS).open("rb") as f:
            saved = pickle.load(f)
        restore, done_steps = saved["params"], int(saved["env_steps"])
        if done_steps >= total:
            print(f"{out}: already trained {done_steps} of {total} steps", file=sys.stderr)
            return 0
    elif (out / PARAMS).is_file():
        raise SystemExit(f"{out} already holds a PPO run; use --resume or another --out")
    try:
        env = BraxPostureEnv(**cfg["env"])
    except (ConfigError, TypeError, ValueError) as e:
        raise SystemExit(f"config section 'env': {e}") from None
    from mjx_posture.learn import ppo_actor

    spec, actor, meta = ppo_actor.spec_of(cfg["actor"]), None, dict(config=cfg, seed=args.seed)
    if spec is not None:
        from mjx_posture.config_io import to_dict
        from mjx_posture.learn.checkpoint import CheckpointError

        if args.resume:  # the saved policy is the whole actor: the source is not read again
            saved_net = json.loads((out / "ppo.json").read_text()).get("actor_network")
            if saved_net is None:
                raise SystemExit(f"--resume: {out} was not trained with an 'actor' section")
            actor = (ppo_actor.network_config(saved_net), restore[1])
        else:
            try:
                actor = ppo_actor.start(spec, args.seed)
            except (CheckpointError, ValueError) as e:
                raise SystemExit(f"config section 'actor': {e}") from None
        meta["actor_network"] = to_dict(actor[0])
    (out / "ppo.json").write_text(json.dumps(meta, indent=1))
    # A resume keeps the rows up to the saved parameters: later ones would be written again.
    log = CsvLog(out / "progress.csv", CSV_FIELDS).start(
        resume=args.resume, keep=lambda r: int(r["env_steps"]) <= done_steps)
    logged = {int(r["env_steps"]) for r in log.kept}
    t0 = time.perf_counter()

    def progress(step, metrics):
        last[0] = max(last[0], int(step))
        if int(step) == 0 and base[0] in logged:
            return  # the policy of a row already logged (a resume, or the warm-up's end)
        row = dict(env_steps=base[0] + int(step), wall_s=round(time.perf_counter() - t0, 2),
                   episode_reward=float(metrics.get("eval/episode_reward", float("nan"))),
                   episode_standing_s=float(metrics.get("eval/episode_standing_s", float("nan"))),
                   episode_fell=float(metrics.get("eval/episode_fell", float("nan"))),
                   episode_broken=float(metrics.get("eval/episode_broken", float("nan"))),
                   episode_length=float(metrics.get("eval/avg_episode_length", float("nan"))),
                   sps=float(metrics.get("training/sps", float("nan"))))
        log.append([row])
        logged.add(row["env_steps"])
        print(f"ppo: {row['env_steps']} env steps, standing {row['episode_standing_s']:.2f} s/episode, "
              f"broken {row['episode_broken']:.3f}/episode, {row['wall_s']:.0f} s", file=sys.stderr, flush=True)
        if row["episode_broken"] > 0:
            print("WARNING: evaluation episodes ended in broken states (counted in progress.csv)",
                  file=sys.stderr)

    def keep(step, make_policy, params):
        last[0] = max(last[0], int(step))
        _save_params(out, params, base[0] + int(step))

    # A value warm-up is a first call with the policy's gradient stopped; the second goes
    # on from its parameters (Brax rounds each call's steps up to whole training epochs).
    warmup = spec.value_warmup_steps if spec is not None else 0
    params = restore
    for end, frozen in ([(warmup, True)] if warmup else []) + [(total, False)]:
        if done_steps >= end:
            continue
        base, last = [done_steps], [0]
        print(f"ppo: {'value warm-up (the actor fixed)' if frozen else 'training'} from {done_steps} "
              f"to {end} env steps", file=sys.stderr, flush=True)
        kw = dict(cfg["ppo"], num_timesteps=end - done_steps)
        if frozen:  # the warm-up's policy is the start's: one evaluation, at its end, says enough
            kw["num_evals"] = min(int(kw.get("num_evals", 1)), 1)
        with _brax_on_new_jax():
            _, params, _ = ppo_train.train(
                environment=env, network_factory=factory_of(cfg, actor, frozen), progress_fn=progress,
                policy_params_fn=keep, seed=args.seed, restore_params=params, **kw)
        done_steps += max(last[0], end - done_steps)
        _save_params(out, params, done_steps)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
