"""Separate evaluations of one recipe's training seeds, pooled: ``evaluate --pool``.

A learner that trains one seed per program (Brax's PPO), or seeds trained in separate
calls, leaves one ``results.json`` per seed. Evaluated on the same tests (protocols,
conditions, draws, test seeds and horizon), they pool into one set of training seeds,
summarised like a multi-seed run's: each seed's mean, the mean over seeds with its 95 %
confidence interval, the median of the medians and the broken tests
(:func:`mjx_posture.eval.trials.over_seeds`).
"""

from __future__ import annotations

from typing import Sequence


def _tests(agent: dict) -> dict:
    """What identifies an evaluation's tests: per protocol and condition, the number of
    tests and the test seeds they ran on."""
    return {(proto, cond): (c["n"], tuple(sorted(c.get("per_seed", {}))))
            for proto, p in agent["protocols"].items() for cond, c in p["conditions"].items()}


def pool(results: Sequence[dict], name: str) -> dict:
    """The agents of ``results`` (``results.json`` contents), one per training seed, as the
    seeds of one run named ``name``; each keeps its own run as ``meta.source_run``."""
    agents = [(label, agent) for res in results for label, agent in res.items()]
    if len(agents) < 2:
        raise ValueError(f"--pool needs two or more evaluated agents (training seeds); got {len(agents)}")
    ref_label, ref = agents[0]
    # No variant reads "" in a current results.json and is absent from older ones.
    field = lambda agent, key: agent["meta"].get(key) or None  # noqa: E731
    for label, agent in agents[1:]:
        for key in ("horizon", "variant"):
            if field(agent, key) != field(ref, key):
                raise ValueError(f"{label} has {key} {field(agent, key)!r}, {ref_label} "
                                 f"{field(ref, key)!r}; pool evaluations of one recipe on the same tests")
        if _tests(agent) != _tests(ref):
            raise ValueError(f"{label} and {ref_label} ran different tests (protocols, conditions, "
                             "draws per condition or test seeds)")
    seeds = [agent["meta"]["train_seed"] for _, agent in agents]
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"training seeds {seeds} repeat; pool one evaluation per training seed")
    checkpoint = "+".join(sorted({agent["meta"]["checkpoint"] for _, agent in agents}))
    out = {}
    for i, (label, agent) in enumerate(agents):
        meta = dict(agent["meta"], run=name, checkpoint=checkpoint, seed_index=i, n_seeds=len(agents),
                    source_run=agent["meta"]["run"], source_label=label)
        out[f"{name}#{meta['train_seed']}"] = dict(agent, meta=meta)
    return out
