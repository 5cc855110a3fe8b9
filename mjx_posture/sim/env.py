"""The drop-test standing environment (the paper's task) on MJX.

``make_env(**overrides)`` builds a :class:`PostureEnv`; ``reset(key)`` and
``step(state, action)`` are pure, ``jit``- and ``vmap``-able functions of
:class:`EnvState` pytrees. One env step is ``control_dt`` (0.01 s) of simulation made of
``substeps`` physics steps with the excitations held constant, as in osim-rl.

Observation: 169 values in six groups (:data:`OBS_GROUPS`), laid out and built by
:mod:`mjx_posture.sim.observation`. Each env's test conditions (drop height, floor
inclination, noise levels) are a :class:`Scenario` (:mod:`mjx_posture.sim.scenario`),
sampled from the config by ``reset`` or given to ``reset_with``.

Perception noise (Gaussian, per-env sigma) is added to the whole observation; actuation
noise to the excitations before they are clipped to [0, 1]. With ``obs_estimator:
kinematic`` the agent reads the noisy observation with its pose values refitted
(:mod:`mjx_posture.sim.estimation`); the default, ``none``, is the paper's.

Reward: the paper's eqs. (1)-(4), see :class:`mjx_posture.config.RewardConfig`.

Termination (``done = 1``, ``info["terminated"] = 1``):

* a fall: pelvis height below ``termination_height`` (0.6 m, the paper's), or the pelvis
  rolled more than ``termination_roll_deg`` (60 deg) to the side. The second rule is
  ours: the pelvis's three OpenSim rotations (tilt, list, rotation, Z-X-Y) are singular
  at a list of 90 deg (the up axis lying along the lateral one), where tilt and rotation
  rates grow without bound in OpenSim as here. A body rolled that far is lying, not
  standing, but its pelvis can still be above 0.6 m, so without the rule the singularity
  was reached during "standing". The roll is the angle of the pelvis's up axis above
  the horizontal plane's lateral direction, asin(up . y), which equals |list| whatever the
  tilt and rotation; forward and backward collapses still end by height alone.
* a broken state: anything non-finite (``info["nonfinite"]`` counts such steps), or a
  physically implausible one (``info["implausible"]`` counts them; bounds in
  :data:`IMPLAUSIBLE`). Neither is ever standing time: :mod:`mjx_posture.eval.evaluate`
  reports such tests separately and the trainer refuses their transitions.

Truncation: the time limit.

Precision: ``reset`` and ``step`` trace every matrix product at float32 (``highest``),
whatever the caller's ``jax_default_matmul_precision``: on a GPU the default lets XLA use
TF32 (10-bit mantissa inputs), and the physics a policy trains on, is evaluated on and is
benchmarked on must be the same physics.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct
from mujoco import mjx

from mjx_posture import config as cfgmod
from mjx_posture.sim import contact as hc
from mjx_posture.sim import estimation
from mjx_posture.sim import kinematics as kin
from mjx_posture.sim import model as modelmod
from mjx_posture.sim import muscle as mus
from mjx_posture.sim import observation as obsmod
from mjx_posture.sim import physics
from mjx_posture.config import EnvConfig
from mjx_posture.sim.model_facts import GRAVITY
# The observation's layout and the per-env scenario have modules of their own; all their
# public names stay importable from here too (``from mjx_posture.sim.env import Scenario``);
# OBS_GROUP_SIZES, euler_xyz and sample_dist only for that.
from mjx_posture.sim.observation import OBS_GROUP_SIZES, OBS_GROUPS, OBS_SIZE, euler_xyz  # noqa: F401
from mjx_posture.sim.scenario import Scenario, floor_quat, sample_dist, sample_scenario  # noqa: F401
from mjx_posture.sim.rollouts import rollout  # noqa: F401,E402  (public name)

ACTION_SIZE = 22
# Eq. (2)'s penalty terms by name, in the paper's order: sum(m^2), (H - H0)^2, the left
# and right foot shares, and the missing double support (1 - R_GRF). Each is logged as
# metrics["penalty_<term>"] (weighted, before the division by the normaliser).
REWARD_TERMS = ("activation", "height", "foot_left", "foot_right", "contact")

# A state beyond any of these is not a physical human (``info["implausible"]``): joint
# speeds several times the fastest measured in sport (~40 rad/s at the shoulder in a
# pitch, ~25 rad/s at the knee in a kick), the body flung or sunk far from the floor.
IMPLAUSIBLE = dict(
    angular_speed=100.0,  # rad/s, any rotational coordinate
    linear_speed=20.0,  # m/s, any pelvis translation
    pelvis_height_max=3.0,  # m
    pelvis_height_min=-1.0,  # m (only the feet touch the floor: a fall sinks through it)
)


@struct.dataclass
class EnvState:
    data: mjx.Data
    muscle: physics.MuscleState
    scenario: Scenario
    obs: jax.Array  # (169,)
    reward: jax.Array  # ()
    done: jax.Array  # () 1.0 when the episode ended at this step (fall or time limit)
    metrics: dict = struct.field(default_factory=dict)
    info: dict = struct.field(default_factory=dict)


def _exact(fn):
    """``fn`` traced at float32 matrix-product precision (the module docstring's why)."""
    @functools.wraps(fn)
    def wrapped(*args, **kwargs):
        with jax.default_matmul_precision("highest"):
            return fn(*args, **kwargs)
    return wrapped


class PostureEnv:
    """Batched-friendly standing environment; see the module docstring."""

    observation_size = OBS_SIZE
    action_size = ACTION_SIZE

    def __init__(self, config: EnvConfig = EnvConfig(), auto_reset: bool = False):
        cfgmod.validate(config)
        self.config = config
        self.auto_reset = auto_reset
        self.mj_model, self.mjx_model, self.info = modelmod.load(
            config.substeps, config.control_dt, config.solver_iterations, config.ls_iterations,
            config.contact == "mujoco")
        self.spheres = (hc.spheres(self.mj_model, self.info.tree)
                        if config.contact == "hunt_crossley" else None)
        self.params = mus.default_params()
        self.dt = config.control_dt
        # ``auto`` settles here, once per env, on the backend the env is built under.
        self.rigid_body = physics.resolve_rigid_body(config.rigid_body)
        self._tree = physics.pipeline_tree(self.info, self.rigid_body)  # the observation's kinematics
        self.body_weight = self.info.total_mass * GRAVITY
        self._template = self._make_template()
        self._estimate = estimation.make(config.obs_estimator, self)
        # Jitted entry points: results are always committed device arrays, so a state
        # from ``reset`` and one from ``step`` hit the same compiled ``step``. Inside an
        # outer jit/vmap these inline.
        self.reset = jax.jit(_exact(self._reset))
        self.reset_with = jax.jit(_exact(self._reset_with))
        self.step = jax.jit(_exact(self._step))

    # ----------------------------------------------------------------- observation
    def observe(self, d: mjx.Data, qacc, activation):
        """Noise-free 169-vector from kinematics-consistent data ``d``."""
        return obsmod.observe(self.info, d, qacc, activation)

    def perceive(self, clean, sigma, key):
        """What the agent reads: ``clean`` plus perception noise, through the config's
        ``obs_estimator``."""
        obs = clean + sigma * jax.random.normal(key, clean.shape)
        return obs if self._estimate is None else self._estimate(obs)

    # ----------------------------------------------------------------------- reset
    def _make_template(self):
        """Everything of a reset that does not depend on the scenario (computed once)."""
        m = self.mj_model
        d = mujoco.MjData(m)
        d.qpos[:] = self.info.qpos0
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_tendon(m, d)
        a0 = jnp.full((ACTION_SIZE,), 0.05, jnp.float32)  # OpenSim's default activation
        if self.config.tendon == "elastic":
            fibre = mus.equilibrium_fibre_length(jnp.asarray(d.ten_length, jnp.float32), a0,
                                                 self.params)
        else:
            fibre = mus.fibre_from_mtu_rigid(jnp.asarray(d.ten_length, jnp.float32), self.params)
        zeros = jnp.zeros(m.nv, jnp.float32)
        obs = self.observe(d, zeros, a0)
        data = mjx.make_data(self.mjx_model).replace(qpos=jnp.asarray(self.info.qpos0))
        data = data.tree_replace(kin.tendon_constants(self.info.tree))  # set once, here
        # body_pos y entries of the 13 real bodies: shifted by the drop height at reset.
        lift = np.zeros(OBS_SIZE, np.float32)
        lift[OBS_GROUPS["body_pos"]][3 + 1::3] = 1.0
        return dict(data=data, muscle=physics.MuscleState(a0, fibre), obs=obs,
                    lift=jnp.asarray(lift))

    def sample_scenario(self, key) -> Scenario:
        return sample_scenario(self.config, key)

    def start_height(self, sc: Scenario):
        """Pelvis height above the default at reset: drop height + incline offset."""
        off = 0.0
        if self.config.incline_offset:
            off = 0.5 * (jnp.abs(jnp.sin(sc.incline_forward)) + jnp.abs(jnp.sin(sc.incline_lateral)))
        return sc.drop_height + off

    def _reset(self, key) -> EnvState:
        """A new episode with a scenario sampled from the config (``env.reset``)."""
        k_sc, k_ep = jax.random.split(key)
        return self._reset_with(k_ep, self.sample_scenario(k_sc))

    def _reset_with(self, key, scenario: Scenario) -> EnvState:
        """A new episode under an explicit scenario (``env.reset_with``; used by the
        evaluation protocols)."""
        t = self._template
        lift = self.start_height(scenario)
        qpos = t["data"].qpos.at[self.info.pelvis_ty_qpos].add(lift)
        data = t["data"].replace(qpos=qpos)
        k_noise, k_next = jax.random.split(key)
        clean = t["obs"] + lift * t["lift"]
        obs = self.perceive(clean, scenario.obs_sigma, k_noise)
        z = jnp.zeros((), jnp.float32)
        metrics = self._zero_metrics()
        info = dict(key=k_next, steps=jnp.zeros((), jnp.int32), episode_return=z,
                    terminated=z, truncated=z, final_obs=obs, nonfinite=z, implausible=z)
        return EnvState(data, t["muscle"], scenario, obs, z, z, metrics, info)

    def _zero_metrics(self):
        z = jnp.zeros((), jnp.float32)
        return dict(standing_time=z, episode_return=z, pelvis_height=z, grf_right=z,
                    grf_left=z, both_feet=z, penalty=z, pelvis_roll=z, penetration=z,
                    **{f"penalty_{k}": z for k in REWARD_TERMS})

    # ------------------------------------------------------------------------ step
    def _model_for(self, sc: Scenario):
        """The MJX model of this env's scenario: MuJoCo contacts need the floor geom
        itself tilted; Hunt-Crossley contacts only its normal (see ``step``)."""
        m = self.mjx_model
        if self.spheres is not None:
            return m
        q = floor_quat(sc.incline_forward, sc.incline_lateral)
        return m.replace(geom_quat=m.geom_quat.at[self.info.floor_geom].set(q))

    def reward(self, activation, pelvis_height, grf_vertical):
        """Paper eqs. (1)-(4). ``grf_vertical`` (2,) is (right, left) in N.

        Returns (reward, penalty terms, Penalty, R_GRF): the terms are eq. (2)'s
        weighted penalties by name (:data:`REWARD_TERMS`); Penalty is their sum and
        Reward = grf_bonus R_GRF - Penalty / normaliser.
        """
        r = self.config.reward
        w = grf_vertical / self.body_weight
        both = jnp.all(grf_vertical > r.contact_threshold).astype(jnp.float32)
        terms = dict(activation=r.w_act * jnp.sum(activation ** 2),
                     height=r.w_height * (pelvis_height - r.h0) ** 2,
                     foot_left=r.w_foot * (1.0 - w[1] / r.foot_share) ** 2,
                     foot_right=r.w_foot * (1.0 - w[0] / r.foot_share) ** 2,
                     contact=r.w_contact * (1.0 - both))
        penalty = sum(terms[k] for k in REWARD_TERMS)
        return r.grf_bonus * both - penalty / r.normaliser, terms, penalty, both

    def _step(self, state: EnvState, action: jax.Array) -> EnvState:
        """One control step (``control_dt``) with excitations ``action`` (22,) in [0, 1]."""
        action = jnp.asarray(action)
        if action.shape != (ACTION_SIZE,):
            raise ValueError(f"action must have shape ({ACTION_SIZE},) per env (got "
                             f"{action.shape}); vmap step over a batch of envs")
        sc = state.scenario
        key, k_act, k_obs, k_reset = jax.random.split(state.info["key"], 4)
        u = action + sc.act_sigma * jax.random.normal(k_act, action.shape)
        u = jnp.clip(u, 0.0, 1.0)
        m = self._model_for(sc)
        normal = hc.plane_normal(sc.incline_forward, sc.incline_lateral)

        def body(_, carry):
            d, ms, _ = carry
            d_next, ms, _, grf = physics.physics_step(m, self.info, self.params, self.config.tendon,
                                                      d, ms, u, self.spheres, normal,
                                                      self.rigid_body)
            if self.spheres is not None:
                # Under Hunt-Crossley both equal qacc and no physics step reads them: set
                # once after the loop, not carried (each a copy per physics step on a GPU).
                d_next = d_next.replace(qacc_smooth=d.qacc_smooth, qacc_warmstart=d.qacc_warmstart)
            return d_next, ms, grf

        grf0 = jnp.zeros((2, 3), jnp.float32)
        d, ms, grf = jax.lax.fori_loop(0, self.config.substeps, body,
                                       (state.data, state.muscle, grf0),
                                       unroll=self.config.substep_unroll)
        if self.spheres is not None:
            d = d.replace(qacc_smooth=d.qacc, qacc_warmstart=d.qacc)
        d_kin = kin.kinematics(m, d, self._tree)
        clean = self.observe(d_kin, d.qacc, ms.activation)
        obs = self.perceive(clean, sc.obs_sigma, k_obs)
        height = d.qpos[self.info.pelvis_ty_qpos]
        grf_v = grf[:, 2]
        reward, terms, penalty, both = self.reward(ms.activation, height, grf_v)
        steps = state.info["steps"] + 1
        roll = self.pelvis_roll(d_kin)
        nonfinite, implausible = self.broken(d, ms, obs)
        broken = nonfinite | implausible
        fell = ((height < self.config.termination_height)
                | (roll > np.deg2rad(self.config.termination_roll_deg)))
        # NaN < 0.6 is False: a broken state ends the episode explicitly, never "stands".
        terminated = (fell | broken).astype(jnp.float32)
        max_steps = jnp.round(sc.time_limit / self.dt).astype(jnp.int32)
        truncated = (1.0 - terminated) * (steps >= max_steps).astype(jnp.float32)
        done = jnp.maximum(terminated, truncated)
        ep_return = state.info["episode_return"] + reward
        metrics = dict(standing_time=steps.astype(jnp.float32) * self.dt,
                       episode_return=ep_return, pelvis_height=height,
                       grf_right=grf_v[0], grf_left=grf_v[1], both_feet=both, penalty=penalty,
                       pelvis_roll=roll, penetration=self.penetration(d_kin, normal),
                       **{f"penalty_{k}": terms[k] for k in REWARD_TERMS})
        info = dict(key=key, steps=steps, episode_return=ep_return, terminated=terminated,
                    truncated=truncated, final_obs=obs,
                    nonfinite=state.info["nonfinite"] + nonfinite.astype(jnp.float32),
                    implausible=state.info["implausible"] + implausible.astype(jnp.float32))
        new = EnvState(d, ms, sc, obs, reward, done, metrics, info)
        if self.auto_reset:
            new = self._auto_reset(new, k_reset)
        return new

    def pelvis_roll(self, d: mjx.Data) -> jax.Array:
        """Sideways roll (rad) of the pelvis: its up axis's elevation towards the world
        lateral axis, asin(|up . y|); equal to |pelvis_list| (see the module docstring)."""
        up_y = d.xmat[self.info.pelvis_body].reshape(3, 3)[1, 2]  # world y of the OpenSim y
        return jnp.arcsin(jnp.clip(jnp.abs(up_y), 0.0, 1.0))

    def penetration(self, d: mjx.Data, normal) -> jax.Array:
        """Deepest contact-sphere penetration into the floor plane through the origin
        with unit ``normal`` (m; < 0 when clear)."""
        geoms = self.info.foot_geoms
        radius = self.mj_model.geom_size[geoms, 0].astype(np.float32)  # static
        return jnp.max(radius - d.geom_xpos[geoms] @ normal)

    def broken(self, d: mjx.Data, ms: physics.MuscleState, obs) -> tuple[jax.Array, jax.Array]:
        """(non-finite, implausible) flags of a state; see :data:`IMPLAUSIBLE`."""
        leaves = (d.qpos, d.qvel, ms.activation, ms.fibre_length, obs)
        nonfinite = ~jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in leaves]))
        b = IMPLAUSIBLE
        lin = self.info.linear_dofs
        ang = self.info.angular_dofs
        height = d.qpos[self.info.pelvis_ty_qpos]
        implausible = ((jnp.max(jnp.abs(d.qvel[ang])) > b["angular_speed"])
                       | (jnp.max(jnp.abs(d.qvel[lin])) > b["linear_speed"])
                       | (height > b["pelvis_height_max"]) | (height < b["pelvis_height_min"]))
        return nonfinite, implausible & ~nonfinite

    def _auto_reset(self, state: EnvState, key) -> EnvState:
        fresh = self._reset(key)
        fresh_info = dict(fresh.info, final_obs=state.obs, terminated=state.info["terminated"],
                          truncated=state.info["truncated"], nonfinite=state.info["nonfinite"],
                          implausible=state.info["implausible"])
        fresh = fresh.replace(info=fresh_info)
        done = state.done > 0.5

        def pick(a, b):
            return jnp.where(done, a, b)

        keep = dict(reward=state.reward, done=state.done, metrics=state.metrics)
        merged = jax.tree_util.tree_map(pick, fresh, state)
        return merged.replace(**keep)


def make_env(config: EnvConfig | None = None, auto_reset: bool = False, **overrides) -> PostureEnv:
    """Build the env from a config and/or keyword overrides of :class:`EnvConfig` fields.

    ``make_env(drop_height=0.06, obs_noise=0.02, time_limit=600.0)``; unknown keys and
    impossible values raise :class:`~mjx_posture.config.ConfigError`.

    An env is a value of its config (nothing in it changes after construction), and the
    same config gives back the same env object: its jitted ``reset``, ``reset_with`` and
    ``step`` are then traced once per process and input shape, not once per caller. Each
    new env object costs a fresh trace of the physics, 2-5 s on a CPU and 2-4 times that
    inside a ``vmap``, which a second evaluation, a resumed search or a notebook's second
    CLI call would otherwise pay again. ``PostureEnv(config)`` always builds a new one.
    """
    config = config or EnvConfig()
    if overrides:
        config = cfgmod.replace(config, **overrides)
    return _shared_env(config, bool(auto_reset))  # a call that raises is never cached


@functools.lru_cache(maxsize=8)
def _shared_env(config: EnvConfig, auto_reset: bool) -> PostureEnv:
    return PostureEnv(config, auto_reset=auto_reset)
