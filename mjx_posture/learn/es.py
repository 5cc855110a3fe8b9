"""Evolution strategies for controller parameters: ``python -m mjx_posture.es``.

    python -m mjx_posture.es [--popsize 48] [--envs-per-member 4] [--seconds 2.5]
                             [--seconds-start S] [--generations 60] [--drop 0 0.04]
                             [--set ENV_FIELD=VALUE] [--seeds 1] [--out runs/es] [--resume]
    python -m mjx_posture.es --init pretrained --set 'obs_noise={uniform: [0, 0.03]}' ...
    python -m mjx_posture.es --actor pretrained:clone_es [--train coordinator/dense_1 ptanh] ...

OpenAI-ES (Salimans et al. 2017): antithetic Gaussian perturbations of the flat
parameter vector, centred-rank fitness shaping, Adam on the estimated gradient. One
generation is one compiled call: ``popsize x envs_per_member`` envs (drops sampled from
``--drop``) run with the controller of their member, and a member's fitness is the mean
standing time of its envs (ties broken by the paper's reward, worth at most 2 ms). The
mean itself runs as one more member (``centre_fitness``). An episode that ends in a
broken state (non-finite or implausible) scores 0 and is counted, never standing time.

The linear controller starts from zero feedback around OpenSim's 0.05 excitation, or
with ``--init`` from a tuned one (the shipped controller, or a run's ``controller.npz``):
fine-tuning it in a harder env than it was tuned in (noise, inclines).

By default every env of every member draws its own scenario (drop height, noise). With
``--common-scenarios`` all members, the mean included, run the same
``envs_per_member`` scenarios in a generation (common random numbers; new ones every
generation): the two members of an antithetic pair then differ only by their parameters,
so the ranks measure parameters rather than draws. The price: each step follows the
few scenarios of its generation. On the CPU (32 members x 2 envs, the actor under noise,
RESULTS.md) its mean standing was lower than with independent draws; it is an option,
off by default.

Episodes run to their first fall (:func:`mjx_posture.sim.episodes.until_fallen`), so a
generation costs what its longest-standing env needs. With ``--seconds-start`` the
horizon starts short and doubles, on the device, each time the population's mean
stands ``GROW_AT`` of it, up to ``--seconds``.

``--seeds N`` runs N independent searches (seeds ``--seed`` ... ``--seed + N - 1``) side
by side in one compiled program (``vmap``): a generation costs what the slowest seed's
longest-standing env needs, and each seed grows its own horizon.

With ``--actor SOURCE`` the search is over the paper's modular actor instead of the
linear controller (:class:`mjx_posture.learn.actor_controller.ActorController`): it starts
from the policy ``SOURCE`` (``pretrained:NAME``, a shipped agent, or ``RUN_DIR:NAME``, a
run's policy checkpoint), searches the parameters ``--train`` names (default :data:`ACTOR_TRAIN`) and
holds the rest and the normaliser at the source's. No critic is involved: this is the learner
for the paper's actor that the critic check (RESULTS.md) points to. ``--set`` changes the
env the members are scored in, e.g. ``--set obs_noise=0.02`` (fields of
:class:`mjx_posture.config.EnvConfig`). ``--set obs_estimator=kinematic`` makes the linear
controller read the pose fitted to the noisy observation (:mod:`mjx_posture.sim.estimation`);
its ``controller.npz`` keeps that, so evaluate and render read it the same way.

Outputs in ``--out``: ``es.json`` (the arguments), ``es.csv`` (one row per generation
and seed; ``env_steps`` are the seed's, ``env_steps_per_s`` all seeds' together),
``controller.npz`` (the mean controller of every seed, :func:`mjx_posture.learn.controllers.save`,
with a leading seed axis when ``--seeds`` > 1; rewritten atomically every generation;
``python -m mjx_posture.evaluate --run OUT`` evaluates every seed) and
``checkpoints/latest`` (the whole ES state by name, leading seed axis, for ``--resume``).
With ``--actor``, instead of ``controller.npz``: ``config.yaml`` (the source's config, with
the env ES scored in and one seed per search) and the policy checkpoint ``es_mean`` (the
mean actor of every seed and the source's normaliser, written with ``latest``), so
``python -m mjx_posture.evaluate --run OUT --checkpoint es_mean`` evaluates it and
``python -m mjx_posture.pretrained --from OUT:es_mean`` ships it.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from flax import struct

# Search defaults per kind of policy. The actor's values came from perturbing the clone's
# coordinator under noise on the CPU: sigma 0.03-0.1 moves its standing time measurably,
# 0.3 halves it; all parts together tolerate ~0.01-0.03.
SIGMA = dict(linear=0.1, actor=0.03)
LR = dict(linear=0.05, actor=0.01)
# What --actor searches by default: the coordinator's output layer (how the sub-policies
# mix, as a function of the observers' features) and the PTanh output, 3,068 parameters,
# a dimension a population of hundreds can steer (mjx_posture.learn.actor_controller).
ACTOR_TRAIN = ("coordinator/dense_1", "ptanh")
TIE_BREAK = 1e-3  # s of fitness per unit of mean reward per step
GROW_AT = 0.75  # fraction of the episode the population's mean must stand to double it
CSV_FIELDS = ("generation", "seed", "horizon_s", "fitness_mean", "fitness_max", "fitness_min",
              "centre_fitness", "broken", "theta_norm", "env_steps", "wall_s", "env_steps_per_s")


@struct.dataclass
class ESState:
    theta: Any  # (D,) the search distribution's mean
    opt: Any  # Adam state
    key: Any
    generation: Any
    horizon_steps: Any  # () episode length of the next generation, <= OpenES.steps


class OpenES:
    """OpenAI-ES over a controller's parameters on one env configuration."""

    def __init__(self, env, controller, popsize: int = 48, envs_per_member: int = 4,
                 seconds: float = 2.5, sigma: float = 0.1, lr: float = 0.05, chunk: int = 25,
                 common_scenarios: bool = False):
        import jax
        import jax.numpy as jnp
        import optax
        from jax.flatten_util import ravel_pytree

        from mjx_posture.sim import episodes

        if popsize < 2 or popsize % 2:
            raise ValueError(f"popsize must be even and >= 2 (antithetic pairs), got {popsize}")
        if envs_per_member < 1:
            raise ValueError(f"envs_per_member must be >= 1, got {envs_per_member}")
        steps = int(round(seconds / env.dt))
        if steps < 1:
            raise ValueError(f"seconds must cover at least one control step ({env.dt} s)")
        self.env, self.controller = env, controller
        self.popsize, self.envs, self.steps, self.sigma = popsize, envs_per_member, steps, sigma
        flat, self.unravel = ravel_pytree(controller.init())
        self.dim = flat.shape[0]
        self.tx = optax.adam(lr)
        P, E = popsize, envs_per_member
        reset = jax.vmap(env.reset)

        def fitness(thetas, key, max_steps=steps):
            """(score (M, E), broken (M, E), control steps run) of the envs of M members:
            the standing time (s), plus TIE_BREAK x the mean reward per step; 0 for a
            broken episode."""
            M = thetas.shape[0]
            params = jax.vmap(self.unravel)(thetas)
            members = jax.vmap(lambda p, o: controller.policy(p, None, o))

            def act(obs):
                return members(params, obs.reshape(M, E, -1)).reshape(M * E, -1)

            if common_scenarios:  # member m's env e resets with key e: same drop, same noise
                keys = jnp.tile(jax.random.split(key, E), (M, 1))
            else:
                keys = jax.random.split(key, M * E)
            out = episodes.until_fallen(env, act, reset(keys), max_steps, chunk=chunk)
            # Ties (every env of two members standing to the horizon) are broken by the
            # paper's reward per step (in [-1, 2]): worth at most 2 ms of standing.
            per_step = out.episode_return / jnp.maximum(out.standing / env.dt, 1.0)
            score = jnp.where(out.broken, 0.0, out.standing + TIE_BREAK * per_step)
            return score.reshape(M, E), out.broken.reshape(M, E), out.steps

        def generation(state):
            key, k_eps, k_env = jax.random.split(state.key, 3)
            eps = jax.random.normal(k_eps, (P // 2, self.dim))
            eps = jnp.concatenate([eps, -eps])
            # The mean itself runs as one more member: its score is what --out ships.
            thetas = jnp.concatenate([state.theta[None], state.theta + sigma * eps])
            score, broken, ran = fitness(thetas, k_env, state.horizon_steps)
            f = jnp.mean(score[1:], axis=1)
            ranks = jnp.argsort(jnp.argsort(f)).astype(jnp.float32) / (P - 1) - 0.5
            grad = -(ranks @ eps) / (P * sigma)  # of -fitness: optax minimises
            upd, opt = self.tx.update(grad, state.opt, state.theta)
            theta = state.theta + upd
            stats = dict(fitness_mean=jnp.mean(f), fitness_max=jnp.max(f),
                         fitness_min=jnp.min(f), centre_fitness=jnp.mean(score[0]),
                         broken=jnp.sum(broken.astype(jnp.int32)),
                         theta_norm=jnp.linalg.norm(theta), env_steps=ran * (P + 1) * E,
                         horizon_s=state.horizon_steps.astype(jnp.float32) * env.dt)
            # A growing horizon: once the population's mean stands GROW_AT of the episode,
            # the episode doubles (up to the full --seconds).
            grow = jnp.mean(f) >= GROW_AT * state.horizon_steps * env.dt
            horizon = jnp.where(grow, jnp.minimum(2 * state.horizon_steps, self.steps),
                                state.horizon_steps)
            return state.replace(theta=theta, opt=opt, key=key, generation=state.generation + 1,
                                 horizon_steps=horizon), stats

        self.fitness = jax.jit(fitness)
        self.generation = jax.jit(generation, donate_argnums=0)
        # Independent searches side by side: states with a leading seed axis.
        self.generations = jax.jit(jax.vmap(generation), donate_argnums=0)

    def init(self, key, params=None, horizon: float | None = None):
        """The search's start; ``horizon`` (s, default the full ``seconds``) is the
        first episode length of a growing-horizon run."""
        import jax.numpy as jnp
        from jax.flatten_util import ravel_pytree

        theta = ravel_pytree(params if params is not None else self.controller.init())[0]
        steps = self.steps if horizon is None else self.horizon_steps(horizon)
        return ESState(theta, self.tx.init(theta), key, jnp.zeros((), jnp.int32),
                       jnp.asarray(steps, jnp.int32))

    def init_seeds(self, seeds, params=None, horizon: float | None = None):
        """:meth:`init` of every seed in ``seeds``, stacked on a leading axis."""
        import jax
        import jax.numpy as jnp

        states = [self.init(jax.random.PRNGKey(s), params, horizon) for s in seeds]
        return jax.tree_util.tree_map(lambda *x: jnp.stack(x), *states)

    def horizon_steps(self, seconds: float) -> int:
        """Control steps of an episode of ``seconds``, within [1, the full horizon]."""
        return int(min(max(round(seconds / self.env.dt), 1), self.steps))

    def params(self, state):
        """The mean controller's parameters (of every seed, for stacked states)."""
        import jax

        if state.theta.ndim == 2:
            return jax.vmap(self.unravel)(state.theta)
        return self.unravel(state.theta)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog="python -m mjx_posture.es", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--popsize", type=int, default=48, help="members per generation (even)")
    ap.add_argument("--envs-per-member", type=int, default=4)
    ap.add_argument("--seconds", type=float, default=2.5, help="full episode length (s)")
    ap.add_argument("--seconds-start", type=float, default=None,
                    help="first episode length (s); it doubles each time the population's mean "
                         f"stands {GROW_AT:g} of it, up to --seconds (default: --seconds from the start)")
    ap.add_argument("--generations", type=int, default=60)
    ap.add_argument("--sigma", type=float, default=None,
                    help=f"perturbation scale (default {SIGMA['linear']:g}; {SIGMA['actor']:g} with --actor)")
    ap.add_argument("--lr", type=float, default=None,
                    help=f"Adam step size (default {LR['linear']:g}; {LR['actor']:g} with --actor)")
    ap.add_argument("--init", default=None, metavar="CONTROLLER",
                    help="start the linear controller from this one instead of zero feedback: "
                         "'pretrained' (the shipped controller) or a controller.npz (its first "
                         "seed), e.g. to go on tuning it under noise or on inclines")
    ap.add_argument("--actor", default=None, metavar="SOURCE",
                    help="search the paper's actor, starting from this policy: pretrained[:NAME] "
                         "(a shipped agent) or RUN_DIR:NAME (a run's policy checkpoint; its first seed)")
    ap.add_argument("--train", nargs="+", default=list(ACTOR_TRAIN), metavar="NAME",
                    help="with --actor: what is searched: parts (observers policies coordinator "
                         "ptanh), modules (policy_3) or layers (coordinator/dense_1); default "
                         f"{' '.join(ACTOR_TRAIN)}, the coordinator's output layer and PTanh")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="FIELD=VALUE",
                    help="env config field the members are scored in, e.g. obs_noise=0.02 "
                         "(repeatable; --drop and --seconds set drop_height and time_limit)")
    ap.add_argument("--drop", type=float, nargs=2, default=[0.0, 0.04], metavar=("LO", "HI"),
                    help="drop heights (m), uniform (default 0 0.04, the training range)")
    ap.add_argument("--common-scenarios", action="store_true",
                    help="every member runs the same envs_per_member scenarios (drops, noise) in a "
                         "generation, new ones each generation (default: each env its own)")
    ap.add_argument("--seed", type=int, default=0, help="the first seed")
    ap.add_argument("--seeds", type=int, default=1, help="independent searches in one program")
    ap.add_argument("--out", type=Path, default=Path("runs/es"))
    ap.add_argument("--resume", action="store_true", help="continue from checkpoints/latest")
    ap.add_argument("--checkpoint-every", type=int, default=5, metavar="GENERATIONS")
    ap.add_argument("--budget-s", type=float, default=None, metavar="SECONDS",
                    help="stop (checkpointed, resumable) after the generation that passes this "
                         "wall time; for time-limited machines")
    return ap.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    import jax
    import numpy as np

    from mjx_posture.learn import checkpoint as ck
    from mjx_posture.learn import learner_state as ls
    from mjx_posture import config as cfgmod
    from mjx_posture.learn import controllers
    from mjx_posture.learn.actor_controller import ActorController
    from mjx_posture.learn.controllers import LinearFeedback
    from mjx_posture.csvlog import CsvLog, per_seed
    from mjx_posture.sim.env import make_env

    lo, hi = args.drop
    if not 0 <= lo <= hi:
        raise SystemExit(f"--drop {lo} {hi}: need 0 <= LO <= HI")
    if args.seeds < 1:
        raise SystemExit(f"--seeds must be >= 1, got {args.seeds}")
    if args.actor and args.init:
        raise SystemExit("--init starts the linear controller; --actor searches the paper's actor "
                         "from its own SOURCE: give one of them")
    kind = "actor" if args.actor else "linear"
    sigma = SIGMA[kind] if args.sigma is None else args.sigma
    lr = LR[kind] if args.lr is None else args.lr
    try:
        env_cfg = cfgmod.apply_overrides(cfgmod.EnvConfig(), args.overrides)
        env_cfg = cfgmod.replace(env_cfg, drop_height=cfgmod.uniform(lo, hi), time_limit=args.seconds + 1.0)
        estimator, env_cfg = split_estimator(env_cfg, linear=not args.actor)
        env = make_env(env_cfg)
        start = None
        if args.actor:
            ctrl, src_cfg, _ = ActorController.load(args.actor, args.train)
        elif args.init:
            ctrl, start, _ = controllers.from_source(args.init)
            if start["W"].ndim == 3:  # a --seeds run's file: its first seed
                start = {k: v[0] for k, v in start.items()}
        else:
            ctrl = LinearFeedback(LinearFeedback.standing_reference(env))
        if estimator != "none":
            ctrl = LinearFeedback(ctrl.reference_obs, estimator)
        es = OpenES(env, ctrl, args.popsize, args.envs_per_member, args.seconds, sigma, lr,
                    common_scenarios=args.common_scenarios)
    except (ValueError, FileNotFoundError) as e:  # ConfigError, CheckpointError among them
        raise SystemExit(f"error: {e}") from None
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    seeds = [args.seed + i for i in range(args.seeds)]
    state = es.init_seeds(seeds, start, horizon=args.seconds_start)
    log = CsvLog(out / "es.csv", CSV_FIELDS)
    if args.resume:
        try:
            tree, meta = ck.load(out, "latest")
            if meta.get("seeds", 1) != args.seeds:
                raise SystemExit(f"--resume: {out} holds {meta.get('seeds', 1)} seed(s); "
                                 f"got --seeds {args.seeds}")
            if "seeds" not in meta:  # written before --seeds: one search, no seed axis
                tree = jax.tree_util.tree_map(lambda x: x[None], tree)
            state = jax.device_put(ls.from_named(tree, state))
        except (ck.CheckpointError, ls.LayoutError) as e:
            raise SystemExit(f"--resume: {e}") from None
        done = int(state.generation[0])
        log.start(resume=True, keep=lambda r: int(r["generation"]) <= done)
    else:
        if (out / "checkpoints").is_dir() and any((out / "checkpoints").iterdir()):
            raise SystemExit(f"{out} already holds an ES run; use --resume or another --out")
        log.start()
    (out / "es.json").write_text(json.dumps(dict({k: str(v) if isinstance(v, Path) else v
                                                  for k, v in vars(args).items()},
                                                 sigma=sigma, lr=lr, env=cfgmod.to_dict(env_cfg)),
                                            indent=1))
    if args.actor:  # what evaluate and pretrained read: the source's networks, the ES env
        cfgmod.dump(cfgmod.replace(src_cfg, env=env_cfg, num_seeds=args.seeds, seed=args.seed,
                                   sweep=()), out / "config.yaml")
    print(f"OpenES: {es.dim} parameters, {args.seeds} seed(s) x {args.popsize} members x "
          f"{args.envs_per_member} envs, episodes up to {es.steps} steps", file=sys.stderr)
    started = time.perf_counter()
    while int(state.generation[0]) < args.generations:
        t0 = time.perf_counter()
        state, stats = es.generations(state)
        stats = jax.device_get(stats)
        wall = time.perf_counter() - t0
        g = int(state.generation[0])
        per_s = round(float(stats["env_steps"].sum()) / wall, 1)
        rows = []
        for i, seed in enumerate(seeds):
            row = dict(generation=g, seed=seed, wall_s=round(wall, 3),
                       **{k: float(v[i]) for k, v in stats.items()})
            row["broken"], row["env_steps"] = int(stats["broken"][i]), int(stats["env_steps"][i])
            row["env_steps_per_s"] = per_s
            rows.append(row)
        log.append(rows)
        print(f"gen {g}: horizon {per_seed(rows, 'horizon_s', '{:.2f}')} s, "
              f"fitness mean {per_seed(rows, 'fitness_mean')} s, max {per_seed(rows, 'fitness_max')} s, "
              f"centre {per_seed(rows, 'centre_fitness')} s, broken {per_seed(rows, 'broken', '{}')}, "
              f"{wall:.1f} s", file=sys.stderr, flush=True)
        broken = int(stats["broken"].sum())
        if broken:
            print(f"WARNING: generation {g}: {broken} episodes ended in a broken state "
                  "(scored 0, counted in es.csv)", file=sys.stderr)
        out_of_time = args.budget_s is not None and time.perf_counter() - started >= args.budget_s
        keep = g % args.checkpoint_every == 0 or g == args.generations or out_of_time
        if not args.actor:
            params = es.params(state) if args.seeds > 1 else es.params(
                jax.tree_util.tree_map(lambda x: x[0], state))
            controllers.save(out / "controller.npz", ctrl, params, generation=g, seeds=np.array(seeds))
        elif keep:  # the mean actor of every seed (4 MB each): with latest, not every generation
            save_actor(out, ctrl, es.params(state), g, seeds)
        if keep:
            ck.save(out, "latest", ls.to_named(state), dict(generation=g, seeds=args.seeds), step=g)
        if out_of_time:
            print(f"--budget-s {args.budget_s:g} reached after generation {g}; "
                  "continue with --resume", file=sys.stderr)
            break
    return 0


ACTOR_CHECKPOINT = "es_mean"


def split_estimator(env_cfg, linear: bool):
    """(the linear controller's estimator, the env its members are scored in): evaluate reads
    an ES run's controller.npz in the default env, so ``obs_estimator`` moves into the file;
    the actor's stays in the env, which its run's config.yaml records."""
    from mjx_posture import config as cfgmod
    if not linear:
        return "none", env_cfg
    return env_cfg.obs_estimator, cfgmod.replace(env_cfg, obs_estimator="none")


def save_actor(out: Path, ctrl, params, generation: int, seeds) -> None:
    """The mean actor of every seed (``params``: the searched parts, leading seed axis) as
    the policy checkpoint :data:`ACTOR_CHECKPOINT`, in a training run's layout."""
    import jax
    import numpy as np

    from mjx_posture.learn import checkpoint as ck

    n = len(seeds)
    norm = jax.tree_util.tree_map(lambda x: np.broadcast_to(np.asarray(x), (n,) + np.shape(x)), ctrl.norm)
    ck.save(out, ACTOR_CHECKPOINT, ck.policy_tree(ctrl.actor(params), norm),
            dict(generation=generation, seeds=list(seeds), searched=list(ctrl.train)), step=generation)


if __name__ == "__main__":
    raise SystemExit(main())
