"""Behaviour cloning of a teacher into the paper's modular actor: a warm start for DDPG.

    python -m mjx_posture.imitation [--config iterative] [--teacher pretrained]
        [--envs 64] [--seconds 10] [--rounds 3] [--fit-steps 2000] [--out runs/bc]

DAgger (Ross, Gordon & Bagnell 2011). Round 0 rolls out the teacher (by default the
ES-tuned controller shipped with the package, :func:`mjx_posture.learn.controllers.pretrained`);
each later round rolls out the student, the actor fitted so far. Every visited state is
labelled with the teacher's excitations for it, and the actor of ``--config``'s network
(6 observers, 8 sub-policies, the coordinator, PTanh) is fitted by mean squared error on
all the data gathered so far, with the observation normaliser computed from that data.
An episode that ends (a fall or the time limit) is followed by a fresh one; the state of
a step that broke (non-finite or implausible) is left out and counted.

Output in ``--out``: ``config.yaml`` and the policy checkpoint ``imitation`` (actor and
normaliser, one seed; rewritten after every round), which ``python -m mjx_posture.evaluate --run OUT --checkpoint
imitation`` evaluates like any agent's, and ``imitation.csv`` (per round: data size,
fit loss, the falls and broken states of the round's rollout, whose policy it names).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax

CSV_FIELDS = ("round", "rollout_by", "states", "broken_states", "falls", "env_seconds",
              "fit_loss", "wall_s")
CHECKPOINT = "imitation"


def collect(env, act, params, n_envs: int, steps: int, key):
    """Roll ``n_envs`` envs for ``steps`` control steps under ``act(params, obs (169,)) ->
    (22,)``, starting a fresh episode wherever one ends: (obs (steps, n, 169), valid
    (steps, n): the state's episode did not break on this step, fell (steps, n): it fell
    on this step). ``env`` must not auto-reset (its broken-state counters are then per
    episode)."""
    from mjx_posture.sim.rollouts import rollout

    def keep(t):
        broken = (t.next.info["nonfinite"] + t.next.info["implausible"]) > 0
        # The state acted in is kept unless its episode broke on this step.
        return t.state.obs, ~broken, (t.next.info["terminated"] > 0.5) & ~broken

    return rollout(env, lambda p, o, _: act(p, o), params, key, n_envs, steps, keep=keep,
                   reset_done=True)[1]


def make_fit(agent, batch: int, lr: float):
    """``fit(actor, norm, obs, target, weight, key, steps)``: Adam on the weighted mean
    squared error of the actor's excitations against the teacher's; returns the actor and
    the mean loss of the last 10 % of the steps."""
    tx = optax.adam(lr)

    def loss_fn(actor, norm, obs, target):
        return jnp.mean((agent.policy(actor, norm, obs) - target) ** 2)

    def fit(actor, norm, obs, target, weight, key, steps):
        p = weight / jnp.sum(weight)

        def one(c, k):
            actor, opt = c
            idx = jax.random.choice(k, obs.shape[0], (batch,), p=p)
            loss, g = jax.value_and_grad(loss_fn)(actor, norm, obs[idx], target[idx])
            upd, opt = tx.update(g, opt, actor)
            return (optax.apply_updates(actor, upd), opt), loss

        (actor, _), losses = jax.lax.scan(one, (actor, tx.init(actor)), jax.random.split(key, steps))
        return actor, jnp.mean(losses[-max(steps // 10, 1):])

    return jax.jit(fit, static_argnums=6)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog="python -m mjx_posture.imitation", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", default="iterative", help="training config whose network and env to use")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config overrides")
    ap.add_argument("--teacher", default="pretrained",
                    help="'pretrained' (the shipped controller) or a controller .npz (mjx_posture.learn.es)")
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--seconds", type=float, default=10.0, help="rollout length per round")
    ap.add_argument("--rounds", type=int, default=3, help="DAgger rounds (the first rolls out the teacher)")
    ap.add_argument("--fit-steps", type=int, default=2000, help="Adam steps per round")
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("runs/bc"))
    return ap.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    from mjx_posture.learn import checkpoint as ck
    from mjx_posture import config as cfgmod
    from mjx_posture.learn import controllers
    from mjx_posture.csvlog import CsvLog
    from mjx_posture.learn.ddpg import Normalizer
    from mjx_posture.sim.env import make_env
    from mjx_posture.sim.observation import OBS_SIZE

    for name, v, lo in (("--envs", args.envs, 1), ("--rounds", args.rounds, 1),
                        ("--fit-steps", args.fit_steps, 1), ("--batch", args.batch, 1)):
        if v < lo:
            raise SystemExit(f"{name} must be >= {lo}, got {v}")
    try:
        cfg = cfgmod.load(args.config, args.set)
        teacher, t_params, _ = controllers.from_source(args.teacher)
    except (cfgmod.ConfigError, OSError, ValueError) as e:
        raise SystemExit(f"error: {e}") from None
    cfg = cfgmod.replace(cfg, seed=args.seed, num_seeds=1)
    env = make_env(cfg.env)
    steps = max(int(round(args.seconds / env.dt)), 1)
    agent = ck.make_agent(cfg)
    out = args.out
    if (out / "checkpoints" / CHECKPOINT).is_dir():
        raise SystemExit(f"{out} already holds an imitation run; use another --out")
    out.mkdir(parents=True, exist_ok=True)
    cfgmod.dump(cfg, out / "config.yaml")

    key = jax.random.PRNGKey(args.seed)
    key, k_init = jax.random.split(key)
    actor = agent.init(k_init).actor
    norm = Normalizer.create(OBS_SIZE)
    teacher_act = lambda p, o: teacher.policy(p, None, o)  # noqa: E731
    roll_teacher = jax.jit(lambda k: collect(env, teacher_act, t_params, args.envs, steps, k))
    student_act = lambda p, o: agent.policy(p[0], p[1], o)  # noqa: E731
    roll_student = jax.jit(lambda p, k: collect(env, student_act, p, args.envs, steps, k))
    label = jax.jit(lambda o: teacher.policy(t_params, None, o))
    fit = make_fit(agent, args.batch, args.lr)
    obs_all, w_all, label_all = [], [], []
    log = CsvLog(out / "imitation.csv", CSV_FIELDS).start()
    for r in range(args.rounds):
        t0 = time.perf_counter()
        key, k_roll, k_fit = jax.random.split(key, 3)
        obs, valid, fell = roll_teacher(k_roll) if r == 0 else roll_student((actor, norm), k_roll)
        obs = obs.reshape(-1, OBS_SIZE)
        obs_all.append(np.asarray(obs))
        label_all.append(np.asarray(label(obs)))  # each state is labelled once
        w_all.append(np.asarray(valid, np.float32).reshape(-1))
        data = jnp.asarray(np.concatenate(obs_all))
        weight = jnp.asarray(np.concatenate(w_all))
        norm = Normalizer.create(OBS_SIZE).update(data[weight > 0])
        actor, loss = fit(actor, norm, data, jnp.asarray(np.concatenate(label_all)), weight, k_fit,
                          args.fit_steps)
        row = dict(round=r, rollout_by="teacher" if r == 0 else "student",
                   states=int(np.sum(np.asarray(weight) > 0)), broken_states=int(np.sum(~np.asarray(valid))),
                   falls=int(np.sum(np.asarray(fell))), env_seconds=round(args.envs * steps * env.dt, 2),
                   fit_loss=float(loss), wall_s=round(time.perf_counter() - t0, 2))
        log.append([row])
        print(f"round {r} ({row['rollout_by']}): {row['falls']} falls in {row['env_seconds']:g} env-seconds, "
              f"{row['broken_states']} broken states; fit on {row['states']} states, loss "
              f"{row['fit_loss']:.2e}, {row['wall_s']:.0f} s", file=sys.stderr, flush=True)
        # Every round's actor is kept (atomically), so a killed run leaves its last one.
        ck.save(out, CHECKPOINT, ck.policy_tree(seed_axis(actor), seed_axis(norm)),
                dict(teacher=str(args.teacher), rounds=r + 1, fit_loss=float(loss)), step=r + 1)
    return 0


def seed_axis(tree):
    """A leading seed axis of 1, as the policy checkpoints of training runs have."""
    return jax.tree_util.tree_map(lambda x: np.asarray(x)[None], tree)


if __name__ == "__main__":
    raise SystemExit(main())
