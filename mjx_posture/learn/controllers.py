"""Hand-structured feedback controllers: baselines for "can this model stand at all?".

:class:`LinearFeedback` maps posture errors to excitations,

    u = sigmoid(W f + b),   f = (A obs - A obs_standing) / scale,

where ``A`` picks 25 features out of the observation the agents see (so perception
noise reaches it too), each scaled by a typical error so that a gain of 1 is a sizeable
one for every feature:

* the 11 joint angles the model has (pelvis tilt, list, rotation; hip flexion and
  adduction, knee and ankle of both legs), per 0.1 rad;
* their 11 angular velocities, per 1 rad/s;
* the pelvis height, per 5 cm;
* the pelvis's horizontal position over the feet (forward and lateral, relative to the
  midpoint of the two calcaneus origins), per 5 cm: the balance error.

22 x 25 + 22 = 572 parameters, tuned by :mod:`mjx_posture.learn.es`. The zero-padded slots of
the observation (locked hip rotation, the knees' and ankles' unused coordinates) carry
nothing and are left out, and so is the pelvis's absolute position on the ground.

Controllers follow the agent interface that :class:`mjx_posture.eval.trials.Evaluator`
uses, ``policy(params, norm, obs) -> excitations in [0, 1]`` (``norm`` is ignored), and
:meth:`LinearFeedback.rollout_fn` gives the ``policy_fn(params, obs, key)`` form of
:func:`mjx_posture.rollout`. :class:`Constant` holds the excitations fixed (all zero: the
passive body). :func:`save` / :func:`load` keep one in an ``.npz``, and
:func:`pretrained` loads the one shipped with the package (it stands 360 s on every drop
test of 0-10 cm; RESULTS.md).
"""

from __future__ import annotations

import os
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from mjx_posture.sim import estimation
from mjx_posture.sim.env import ACTION_SIZE, OBS_GROUPS, OBS_SIZE
from mjx_posture.sim.model import OBS_BODIES, OBS_JOINTS

HIGHEST = jax.lax.Precision.HIGHEST
# The controller tuned by ``benchmarks/gpu_es.sh`` (OpenAI-ES, 1024 members x 4 envs, 0-10
# cm drops, 103 generations, 402 s on an H200); RESULTS.md has its evaluation.
PRETRAINED = Path(__file__).resolve().parent.parent / "assets" / "linear_feedback_es.npz"
ANGLE_SCALE = 0.1  # rad
VELOCITY_SCALE = 1.0  # rad/s
POSITION_SCALE = 0.05  # m


def features() -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
    """(A (169, F), scale (F,), names): the feature map ``f = A obs / scale``."""
    cols, scale, names = [], [], []

    def add(weights: dict, s: float, name: str):
        col = np.zeros(OBS_SIZE, np.float32)
        for i, w in weights.items():
            col[i] = w
        cols.append(col)
        scale.append(s)
        names.append(name)

    slots = [(3 * j + k, c) for j, (_, coords) in enumerate(OBS_JOINTS) for k, c in enumerate(coords) if c]
    for group, s, kind in (("joint_pos", ANGLE_SCALE, "angle"), ("joint_vel", VELOCITY_SCALE, "velocity")):
        for slot, coord in slots:
            add({OBS_GROUPS[group].start + slot: 1.0}, s, f"{kind}:{coord}")

    def pos(body, axis):  # body_pos entry of a body's origin, OpenSim axes X fwd, Y up, Z right
        return OBS_GROUPS["body_pos"].start + 3 * OBS_BODIES.index(body) + axis

    add({pos("pelvis", 1): 1.0}, POSITION_SCALE, "pelvis_height")
    for axis, name in ((0, "pelvis_over_feet_forward"), (2, "pelvis_over_feet_lateral")):
        add({pos("pelvis", axis): 1.0, pos("calcn_r", axis): -0.5, pos("calcn_l", axis): -0.5},
            POSITION_SCALE, name)
    return np.stack(cols, axis=1), np.asarray(scale, np.float32), tuple(names)


class LinearFeedback:
    """``u = sigmoid(W f + b)`` with ``f`` the scaled posture errors of :func:`features`."""

    def __init__(self, reference_obs, estimator: str = "none"):
        """``reference_obs`` (169,): the standing observation the errors are taken from
        (:meth:`standing_reference` gives the env's default start). ``estimator``:
        ``'none'`` reads the observation as it comes; ``'kinematic'`` first fits the pose
        to it (:class:`mjx_posture.sim.estimation.KinematicEstimator`), which leaves a
        noise-free observation as it is and cuts the perception noise in the features."""
        A, scale, self.names = features()
        self.reference_obs = np.asarray(reference_obs, np.float32)
        self.estimator = estimator
        self._estimate = estimation.make(estimator)
        self.A = jnp.asarray(A / scale)
        self.num_features = len(self.names)

    @staticmethod
    def standing_reference(env) -> np.ndarray:
        """The noise-free observation of the default standing start (no drop)."""
        from mjx_posture.sim.env import Scenario

        return np.asarray(env.reset_with(jax.random.PRNGKey(0), Scenario.make()).obs)

    def init(self, activation: float = 0.05) -> dict:
        """Zero feedback around a constant excitation (default: OpenSim's 0.05)."""
        return dict(W=jnp.zeros((ACTION_SIZE, self.num_features), jnp.float32),
                    b=jnp.full((ACTION_SIZE,), float(np.log(activation / (1 - activation))),
                               jnp.float32))

    def features(self, obs):
        if self._estimate is not None:
            obs = self._estimate(obs)
        # The difference first, in full precision: the pelvis height and the positions
        # over the feet are small differences of large coordinates.
        return jnp.dot(obs - self.reference_obs, self.A, precision=HIGHEST)

    def policy(self, params, norm, obs, details: bool = False):
        u = jax.nn.sigmoid(jnp.dot(self.features(obs), params["W"].T, precision=HIGHEST) + params["b"])
        return (u, {}) if details else u

    def rollout_fn(self):
        return lambda params, obs, key: self.policy(params, None, obs)


class Constant:
    """Every excitation held at ``params["u"]`` (22,), whatever the body does. With
    :meth:`passive_params`, all zero: the passive body, the reference row of the paper's
    standing figures (how long a body stands that no controller drives)."""

    @staticmethod
    def passive_params() -> dict:
        return dict(u=jnp.zeros((ACTION_SIZE,), jnp.float32))

    def policy(self, params, norm, obs, details: bool = False):
        u = jnp.broadcast_to(params["u"], jnp.shape(obs)[:-1] + (ACTION_SIZE,))
        return (u, {}) if details else u

    def rollout_fn(self):
        return lambda params, obs, key: self.policy(params, None, obs)


def save(path: Path, ctrl: LinearFeedback, params, **meta) -> Path:
    """Write a controller atomically: its parameters, reference observation, feature
    names and ``meta`` (for example the ES generation)."""
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.tmp.npz")
    np.savez(tmp, W=np.asarray(params["W"]), b=np.asarray(params["b"]),
             reference_obs=ctrl.reference_obs, names=np.array(ctrl.names),
             estimator=np.array(ctrl.estimator), **meta)
    os.replace(tmp, path)
    return path


def pretrained() -> tuple[LinearFeedback, dict, dict]:
    """(controller, params, meta) of the shipped ES-tuned controller (:data:`PRETRAINED`)."""
    return load(PRETRAINED)


def from_source(source: str) -> tuple[LinearFeedback, dict, dict]:
    """(controller, params, meta) of ``'pretrained'`` (:func:`pretrained`) or of the
    controller file at the path ``source`` (:func:`load`)."""
    return pretrained() if source == "pretrained" else load(Path(source))


def load(path: Path) -> tuple[LinearFeedback, dict, dict]:
    """(controller, params, meta) from :func:`save`'s file; refuses another feature set."""
    with np.load(Path(path)) as z:
        data = {k: z[k] for k in z.files}
    if "reference_obs" not in data or "names" not in data:
        raise ValueError(f"{path}: not a LinearFeedback controller file (no reference_obs/names)")
    # Files from before the estimator option read the observation as it comes.
    estimator = str(data.pop("estimator", "none"))
    try:
        ctrl = LinearFeedback(data.pop("reference_obs"), estimator)
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None
    names = tuple(str(n) for n in data.pop("names"))
    if names != ctrl.names:
        raise ValueError(f"{path}: its features {names} are not this version's {ctrl.names}")
    params = dict(W=jnp.asarray(data.pop("W")), b=jnp.asarray(data.pop("b")))
    return ctrl, params, data


def main(argv=None) -> int:
    """``python -m mjx_posture.learn.controllers --from pretrained --estimator kinematic
    --out DIR``: the same gains with another estimator, as ``DIR/controller.npz`` (a
    directory ``evaluate --run`` and ``render --run`` read like an ES run's)."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m mjx_posture.learn.controllers", description=main.__doc__)
    ap.add_argument("--from", dest="source", default="pretrained",
                    help="'pretrained' (the shipped controller) or a controller.npz (default pretrained)")
    ap.add_argument("--estimator", required=True, choices=estimation.ESTIMATORS,
                    help="how the controller reads the observation")
    ap.add_argument("--out", type=Path, required=True, help="output directory")
    args = ap.parse_args(argv)
    try:
        ctrl, params, meta = from_source(args.source)
    except (FileNotFoundError, ValueError) as e:
        raise SystemExit(f"--from: {e}") from None
    args.out.mkdir(parents=True, exist_ok=True)
    meta = dict(meta, derived_from=np.array(str(args.source)))
    out = save(args.out / "controller.npz", LinearFeedback(ctrl.reference_obs, args.estimator), params, **meta)
    print(f"wrote {out} (estimator {args.estimator})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
