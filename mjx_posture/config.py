"""Typed, validated configuration: frozen dataclasses, YAML files and ``--set`` overrides.

Every field has a docstring-style comment; unknown keys, wrong types and impossible
values raise :class:`ConfigError` naming the field and what is allowed, before anything
is compiled. Configs are never mutated after loading: derived sizes come from functions.

This module is what a config is: the dataclasses, their defaults (every key the YAML
files may set is documented here) and the range checks of :func:`validate`. Reading and
writing configs (YAML files, ``--set`` overrides, :func:`from_dict`, :func:`to_dict`,
:func:`replace`, :func:`load`, :func:`dump`) is :mod:`mjx_posture.config_io`, whose
names this module re-exports: import them from ``mjx_posture.config``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal


# The env's obs_estimator choices (mjx_posture.sim.estimation.ESTIMATORS reads them here).
Estimator = Literal["none", "kinematic"]
# The env's rigid_body choices (mjx_posture.sim.physics.RIGID_BODIES reads them here).
RigidBody = Literal["auto", "tree", "mjx"]


class ConfigError(ValueError):
    """A configuration value is missing, unknown, mistyped or out of range."""


# ------------------------------------------------------------------- distributions
@dataclass(frozen=True)
class Dist:
    """A scalar sampled per environment at reset.

    YAML forms: a number (fixed), ``{uniform: [lo, hi]}``, ``{normal: [mean, std]}``
    with optional ``clip: [lo, hi]``, or ``{choice: [v1, v2, ...]}``.
    """

    kind: Literal["fixed", "uniform", "normal", "choice"] = "fixed"
    a: float = 0.0  # fixed value, uniform low, or normal mean
    b: float = 0.0  # uniform high, or normal std
    clip: tuple | None = None  # optional (lo, hi) applied after sampling
    values: tuple = ()  # choice values

    def support(self) -> tuple[float, float]:
        """Smallest interval holding every value this distribution can produce."""
        if self.kind == "fixed":
            lo = hi = self.a
        elif self.kind == "uniform":
            lo, hi = self.a, self.b
        elif self.kind == "choice":
            lo, hi = min(self.values), max(self.values)
        else:
            lo, hi = -math.inf, math.inf
        if self.clip is not None:
            lo, hi = max(lo, self.clip[0]), min(hi, self.clip[1])
        return lo, hi

    def to_yaml(self):
        if self.kind == "fixed":
            return self.a
        if self.kind == "choice":
            return {"choice": list(self.values)}
        out = {self.kind: [self.a, self.b]}
        if self.clip is not None:
            out["clip"] = list(self.clip)
        return out


def fixed(v: float) -> Dist:
    return Dist("fixed", float(v))


def uniform(lo: float, hi: float) -> Dist:
    return Dist("uniform", float(lo), float(hi))


def normal(mean: float, std: float, clip=None) -> Dist:
    return Dist("normal", float(mean), float(std), None if clip is None else tuple(clip))


# -------------------------------------------------------------------- environment
@dataclass(frozen=True)
class RewardConfig:
    """The paper's standing reward, eqs. (1)-(4); every eq.-(2) term is a penalty.

    Penalty = w_act |m|^2 + w_height (H - h0)^2 + w_foot (1 - W_L / foot_share)^2
              + w_foot (1 - W_R / foot_share)^2 + w_contact (1 - R_GRF);
    Reward = grf_bonus R_GRF - Penalty / normaliser.
    """

    h0: float = 0.94  # reference pelvis height (m): the default pose
    foot_share: float = 0.65  # each foot's vertical GRF target, fraction of body weight
    w_act: float = 1.0
    w_height: float = 16.0
    w_foot: float = 64.0
    w_contact: float = 128.0
    grf_bonus: float = 2.0
    normaliser: float = 273.0  # 1 + 16 + 64 + 64 + 128
    contact_threshold: float = 1.0  # N: a foot "touches" when its vertical GRF exceeds this


@dataclass(frozen=True)
class EnvConfig:
    """Drop-test standing environment."""

    control_dt: float = 0.01  # s per env step (the paper's, osim-rl's)
    substeps: int = 10  # physics steps per env step (timestep = control_dt / substeps)
    # Ours, a speed option: how many of those physics steps one iteration of the env
    # step's loop runs (fori_loop's unroll; the same physics to float32 rounding). XLA
    # then fuses one step's end with the next's start: on an H100 at 4096 envs, 2 stepped
    # 5.6-6.4 % faster and 5 3.4 %, for a compile 1.5x and 2.8x as long (BENCHMARKS.md).
    substep_unroll: int = 1
    tendon: Literal["elastic", "rigid"] = "elastic"  # elastic = OpenSim's Thelen model
    # hunt_crossley: OpenSim's contact law on the six spheres (exact, explicit, no
    # constraint solver); mujoco: MuJoCo soft contacts calibrated to it (the MJCF pairs).
    contact: Literal["hunt_crossley", "mujoco"] = "hunt_crossley"
    # MuJoCo's constraint solver, used by contact: mujoco only (Hunt-Crossley needs none).
    # With 4 / 6 it left deep contact penetrations unconverged and a foot popped out of
    # the floor at 100-290 rad/s (benchmarks/stress.py); 10 / 10 converges there.
    solver_iterations: int = 10  # MuJoCo Newton iterations per physics step
    ls_iterations: int = 10  # MuJoCo line-search iterations
    time_limit: float = 10.0  # s; the episode is truncated (not terminated) there
    termination_height: float = 0.6  # m; pelvis below this ends the episode (a fall)
    # deg; the pelvis rolled further than this to the side is a fall too (ours, not the
    # paper's: its three rotations are singular at 90 deg of list; see mjx_posture.sim.env)
    termination_roll_deg: float = 60.0
    drop_height: Dist = uniform(0.0, 0.04)  # m above the default pelvis height 0.94
    incline_forward_deg: Dist = fixed(0.0)  # floor pitch; + raises the toes
    incline_lateral_deg: Dist = fixed(0.0)  # floor roll; + raises the left side
    incline_offset: bool = True  # add the paper's sin(theta)/2 per axis to the drop height
    obs_noise: Dist = fixed(0.0)  # Gaussian sigma added to every observation value
    act_noise: Dist = fixed(0.0)  # Gaussian sigma added to excitations before clipping
    # What the agent reads: the noisy observation as it is (none: the paper's), or with
    # its 89 pose values replaced by those of the least-squares pose (kinematic; ours, see
    # mjx_posture.sim.estimation). A noise-free observation is the same under both.
    obs_estimator: Estimator = "none"
    # The rigid-body functions under the Hunt-Crossley physics step and the observation:
    # tree = this model's joint tree unrolled (sim/kinematics.py, sim/rigid_body.py; a
    # third to a half of the compile), mjx = MJX's generic smooth pipeline and mjx.jac,
    # auto = tree on every backend (on a CPU MJX's pipeline compiles 3-4x as long at the
    # same speed; on an H200, one warm machine, the tree steps 11-26 % faster at
    # 1024-8192 envs, mjx 6 % faster at 16384; on an H100 the tree 16 % faster at 4096,
    # mjx 38 % faster at 16384, so from 16384 envs per GPU take mjx). BENCHMARKS.md has
    # both. The same physics to float32 rounding (tests/test_env.py).
    rigid_body: RigidBody = "auto"
    reward: RewardConfig = RewardConfig()


# ------------------------------------------------------------------ learning parts
@dataclass(frozen=True)
class NetworkConfig:
    """Modular actor (observers, sub-policies, coordinator, PTanh) and critic sizes."""

    observer_sizes: tuple = (64, 64, 64)  # per observation group, tanh
    num_policies: int = 8  # K sub-policies
    policy_hidden: int = 256
    coordinator_hidden: int = 256
    # Softmax over K for each muscle (K x 22). An init_from actor of one weight per
    # sub-policy (the shipped clones) starts it with the same actions (its last layer repeated).
    per_muscle_coordination: bool = False
    ptanh_k_min: float = 0.25  # PTanh slope floor: k = sigmoid(.) + k_min
    ptanh_state_dependent: bool = True  # k, x0 from linear branches (authors' code) or free
    critic_sizes: tuple = (256, 256, 256)
    normalize_obs: bool = True  # running mean/std of observations (not in the paper)
    # The networks' matrix products: float32 (exact), tf32 (GPU tensor cores, 10-bit
    # mantissa inputs) or bfloat16 (inputs cast; parameters, activations and Adam in float32).
    # The physics stays float32 whatever this says (the env pins its own precision).
    precision: Literal["float32", "tf32", "bfloat16"] = "float32"
    # What the backward pass keeps of each hidden layer's output: float32, or bfloat16
    # (needs precision bfloat16, whose next product reads that output in bfloat16 anyway):
    # half the memory traffic; the activation's derivative then reads the rounded output.
    saved_activations: Literal["float32", "bfloat16"] = "float32"


@dataclass(frozen=True)
class DDPGConfig:
    """DDPG hyper-parameters (paper defaults)."""

    actor_lr: float = 1e-4
    critic_lr: float = 1e-4
    adam_b1: float = 0.9
    adam_b2: float = 0.999
    gamma: float = 0.99
    tau: float = 5e-3  # soft target update
    batch_size: int = 64
    buffer_size: int = 1_000_000
    warmup_steps: int = 1000  # env steps (all envs together) of random actions first
    updates_per_step: int = 1  # gradient updates per env step of the whole batch
    noise: Literal["gaussian", "ou"] = "gaussian"
    noise_sigma: float = 0.1
    ou_theta: float = 0.15
    max_grad_norm: float = 0.0  # 0: no clipping
    # Ours, a speed option (mjx_posture.learn.flat): each call's gradient updates hold the
    # parameters, targets and Adam moments as one vector per network through the training
    # chunk, a few elementwise kernels per update instead of a few per parameter leaf.
    # Same values to float32 rounding; slower on a CPU at one update per step.
    flat_updates: bool = False
    # Ours, a speed option: how many of a control step's updates_per_step updates one
    # iteration of its update loop runs (lax.scan's unroll; the same updates in the same
    # order). A GPU pays a fixed cost per loop iteration, which capturing the loop as a
    # CUDA graph also removes (BENCHMARKS.md); compiling takes longer the larger it is.
    unroll_updates: int = 1
    # TD3's departures from the paper's DDPG (Fujimoto et al. 2018), each off by default:
    twin_critics: bool = False  # clipped double-Q: two critics, targets take the smaller
    target_noise: float = 0.0  # target policy smoothing: Gaussian std on the target action
    target_noise_clip: float = 0.25  # ... clipped to +- this (excitation units)
    policy_delay: int = 1  # the actor and the targets update every this many critic updates
    # Ours, not the paper's (1 = its rewards): the learner's rewards are the env's times
    # this (replay, targets, Q). Episode returns in metrics.csv stay the env's.
    reward_scale: float = 1.0
    # Ours (TD3+BC, Fujimoto & Gu 2021; 0 = the paper's actor loss): the actor's loss
    # becomes -Q / mean|Q| + bc_weight * mean (pi(s) - a)^2 over the batch, a pull toward
    # the replay's actions that keeps a warm-started actor near its data while the critic
    # is fitted. TD3+BC's alpha 2.5 is bc_weight 0.4.
    bc_weight: float = 0.0
    # Ours: the same pull toward the actor the warm start loaded (a stage's init_from),
    # fixed, where bc_weight's target drifts with the replay: + anchor_weight * mean
    # (pi(s) - pi_0(s))^2, Q scaled as above.
    anchor_weight: float = 0.0
    # Ours (1 = the paper's one-step targets): the critic's target sums the rewards of up
    # to n_step consecutive replayed steps of one env, cut at the episode's end, and
    # bootstraps with gamma ** (steps summed) (mjx_posture.learn.replay.sample_n_step;
    # FastTD3 uses 3). The later steps are the behaviour policy's, uncorrected.
    n_step: int = 1


# What a stage can train (StageConfig.train): the actor's four parts, the critic, and the
# observation normaliser's running statistics, the input layer of both observers and
# critic. One list for the config, the networks and the masks (mjx_posture.learn.schedule).
ACTOR_PARTS = ("observers", "policies", "coordinator", "ptanh")
PARTS = ACTOR_PARTS + ("critic", "normalizer")


@dataclass(frozen=True)
class StageConfig:
    """One training stage: which sub-networks learn, for how long."""

    name: str = "stage"
    episodes: int = 3000  # episodes finished (all envs together) before the stage ends
    env_steps: int = 0  # optional second budget in env steps (all envs); 0 = none
    # Parts that learn (PARTS). The normaliser may learn only with both the observers and
    # the critic, which read it; a stage that does not list it keeps it frozen.
    train: tuple = PARTS
    cycle_policies: bool = False  # only one sub-policy trainable at a time, cycling
    cycle_every: int = 5000  # gradient updates per active sub-policy when cycling
    selection: Literal["stage1", "reward"] = "stage1"  # checkpoint rules (see train.py)
    # Start the stage from a policy checkpoint's actor and normaliser: a best point of the
    # previous stage (e.g. best_median10, refine_best_reward), RUN_DIR:NAME of another
    # run (e.g. runs/bc:imitation, a warm start) or pretrained:NAME, an agent shipped with
    # the package (e.g. pretrained:clone_es).
    init_from: str = ""
    # Ours: the target networks' rate in this stage (0 = ddpg.tau, or the sweep's), e.g. a
    # fast target while only the critic trains and the paper's slow one after.
    tau: float = 0.0


@dataclass(frozen=True)
class TrainConfig:
    """The whole training job."""

    name: str = "run"
    seed: int = 107  # the paper's train seed
    num_seeds: int = 1  # independent agents trained in one program (vmap)
    num_envs: int = 16
    chunk_steps: int = 100  # env steps per compiled chunk (host syncs between chunks)
    max_env_steps: int = 0  # 0: unlimited (stages decide); else a hard cap per seed
    env: EnvConfig = EnvConfig()
    network: NetworkConfig = NetworkConfig()
    ddpg: DDPGConfig = DDPGConfig()
    stages: tuple = (StageConfig(),)
    matmul_precision: Literal["default", "high", "highest"] = "highest"
    # A grid of DDPG settings trained side by side, num_seeds each (mjx_posture.sweep):
    # YAML {ddpg.actor_lr: [1e-4, 3e-4], ...}; held as ((key, (values...)), ...).
    sweep: tuple = ()


# ----------------------------------------------------------------------- validation
def _check(cond: bool, where: str, msg: str):
    if not cond:
        raise ConfigError(f"{where}: {msg}")


def _within(d: Dist, lo: float, hi: float, where: str, unit: str):
    s_lo, s_hi = d.support()
    _check(lo <= s_lo and s_hi <= hi, where,
           f"values must lie in [{lo}, {hi}] {unit}; {d.to_yaml()!r} reaches [{s_lo}, {s_hi}]"
           + (" (add clip: [lo, hi] to bound a normal)" if d.kind == "normal" and d.clip is None else ""))


def validate(obj, where: str = "") -> None:
    """Range checks per config type (called by :func:`from_dict` and :func:`replace`)."""
    p = (where + ".") if where else ""
    if isinstance(obj, EnvConfig):
        _check(obj.control_dt > 0, p + "control_dt", f"must be > 0, got {obj.control_dt}")
        _check(obj.substeps >= 1, p + "substeps", f"must be >= 1, got {obj.substeps}")
        _check(obj.substep_unroll >= 1, p + "substep_unroll",
               f"must be an integer >= 1, got {obj.substep_unroll}")
        _check(obj.solver_iterations >= 1, p + "solver_iterations", "must be >= 1")
        _check(obj.ls_iterations >= 1, p + "ls_iterations", "must be >= 1")
        _check(obj.time_limit > 0, p + "time_limit", f"must be > 0 s, got {obj.time_limit}")
        _check(0.0 < obj.termination_height < 2.0, p + "termination_height", "must be in (0, 2) m")
        _check(0.0 < obj.termination_roll_deg <= 80.0, p + "termination_roll_deg",
               "must be in (0, 80] deg (the pelvis rotations are singular at 90)")
        _within(obj.drop_height, 0.0, 0.5, p + "drop_height", "m")
        _within(obj.incline_forward_deg, -30.0, 30.0, p + "incline_forward_deg", "deg")
        _within(obj.incline_lateral_deg, -30.0, 30.0, p + "incline_lateral_deg", "deg")
        _within(obj.obs_noise, 0.0, 1.0, p + "obs_noise", "(sigma)")
        _within(obj.act_noise, 0.0, 1.0, p + "act_noise", "(sigma)")
    elif isinstance(obj, RewardConfig):
        _check(obj.foot_share > 0, p + "foot_share", "must be > 0")
        _check(obj.normaliser > 0, p + "normaliser", "must be > 0")
    elif isinstance(obj, NetworkConfig):
        _check(len(obj.observer_sizes) >= 1 and all(int(s) >= 1 for s in obj.observer_sizes),
               p + "observer_sizes", "must be a non-empty list of positive ints")
        _check(obj.num_policies >= 1, p + "num_policies", "must be >= 1")
        _check(obj.policy_hidden >= 1 and obj.coordinator_hidden >= 1, p + "policy_hidden",
               "hidden sizes must be >= 1")
        _check(0.0 <= obj.ptanh_k_min, p + "ptanh_k_min", "must be >= 0")
        _check(len(obj.critic_sizes) >= 1 and all(int(s) >= 1 for s in obj.critic_sizes),
               p + "critic_sizes", "must be a non-empty list of positive ints")
        _check(obj.saved_activations == "float32" or obj.precision == "bfloat16",
               p + "saved_activations", f"bfloat16 needs {p}precision: bfloat16 (got "
               f"{obj.precision!r}); allowed otherwise: float32")
    elif isinstance(obj, DDPGConfig):
        for name in ("actor_lr", "critic_lr"):
            _check(getattr(obj, name) > 0, p + name, "must be > 0")
        _check(0 <= obj.gamma < 1, p + "gamma", f"must be in [0, 1), got {obj.gamma}")
        _check(0 < obj.tau <= 1, p + "tau", f"must be in (0, 1], got {obj.tau}")
        _check(obj.batch_size >= 1, p + "batch_size", "must be >= 1")
        _check(obj.buffer_size >= obj.batch_size, p + "buffer_size", "must be >= batch_size")
        _check(obj.warmup_steps >= 0, p + "warmup_steps", "must be >= 0")
        _check(obj.updates_per_step >= 1, p + "updates_per_step", "must be >= 1")
        _check(obj.unroll_updates >= 1, p + "unroll_updates",
               f"must be an integer >= 1, got {obj.unroll_updates}")
        _check(obj.noise_sigma >= 0, p + "noise_sigma", "must be >= 0")
        _check(obj.max_grad_norm >= 0, p + "max_grad_norm", "must be >= 0")
        _check(obj.target_noise >= 0, p + "target_noise", "must be >= 0")
        _check(obj.target_noise_clip >= 0, p + "target_noise_clip", "must be >= 0")
        _check(obj.policy_delay >= 1, p + "policy_delay", "must be >= 1")
        _check(obj.n_step >= 1, p + "n_step", f"must be an integer >= 1, got {obj.n_step}")
        _check(obj.reward_scale > 0, p + "reward_scale", f"must be > 0, got {obj.reward_scale}")
        _check(obj.bc_weight >= 0, p + "bc_weight", f"must be >= 0, got {obj.bc_weight}")
        _check(obj.anchor_weight >= 0, p + "anchor_weight", f"must be >= 0, got {obj.anchor_weight}")
    elif isinstance(obj, StageConfig):
        bad = sorted(set(obj.train) - set(PARTS))
        _check(not bad, p + "train", f"unknown part(s) {bad}; allowed: {list(PARTS)}")
        _check("normalizer" not in obj.train or {"observers", "critic"} <= set(obj.train),
               p + "train", "'normalizer' learns only together with 'observers' and 'critic', "
               "which read it (moving it changes what a frozen observer or critic computes)")
        _check(obj.episodes >= 1, p + "episodes", "must be >= 1")
        _check(obj.env_steps >= 0, p + "env_steps", "must be >= 0")
        _check(obj.cycle_every >= 1, p + "cycle_every", "must be >= 1")
        _check(0 <= obj.tau <= 1, p + "tau", f"must be in [0, 1] (0: ddpg.tau), got {obj.tau}")
        _check(not obj.cycle_policies or "policies" in obj.train, p + "cycle_policies",
               "cycling needs 'policies' in train")
    elif isinstance(obj, TrainConfig):
        _check(obj.num_seeds >= 1, p + "num_seeds", "must be >= 1")
        _check(obj.num_envs >= 1, p + "num_envs", "must be >= 1")
        _check(obj.chunk_steps >= 1, p + "chunk_steps", "must be >= 1")
        _check(obj.max_env_steps >= 0, p + "max_env_steps", "must be >= 0")
        names = [s.name for s in obj.stages]
        _check(len(set(names)) == len(names), p + "stages", f"stage names must be unique: {names}")
        _check(not obj.stages[0].init_from or ":" in obj.stages[0].init_from, p + "stages[0].init_from",
               "the first stage has no checkpoint of its own run to start from: leave it empty, "
               "or warm-start from another run's policy checkpoint as RUN_DIR:NAME "
               "or from a shipped agent as pretrained:NAME")
        from mjx_posture.learn.schedule import own_init_rule

        for i in range(1, len(obj.stages)):
            try:
                own_init_rule(obj, i)
            except ValueError as e:
                raise ConfigError(f"{p}stages[{i}].init_from: {e}") from None
        _check(obj.ddpg.buffer_size >= obj.num_envs, p + "ddpg.buffer_size",
               f"must hold at least one batch of transitions (num_envs = {obj.num_envs})")
        if obj.sweep:
            from mjx_posture import sweep as sw

            _check(sw.check(obj.sweep, p + "sweep") == obj.sweep, p + "sweep",
                   "must be ((key, (values...)), ...): build configs with from_dict / load")
            for values in sw.variants(obj):  # each variant is a valid config (ranges)
                try:
                    sw.variant_config(obj, values)
                except ConfigError as e:
                    raise ConfigError(f"{p}sweep {values}: {e}") from None


# ------------------------------------------------------------- reading and writing
# The YAML / ``--set`` machinery, re-exported so that ``mjx_posture.config`` stays the one
# import path for configs (``cfgmod.load``, ``C.from_dict``, ``C.ConfigError``, ...).
# mjx_posture.config_io imports the dataclasses and validate() above, so this import
# stays at the bottom, after them: config_io then finds them defined. It needs this
# module to be imported first, which mjx_posture/__init__ guarantees (it imports
# mjx_posture.sim.env, which imports this module) before any submodule of the package runs.
from mjx_posture.config_io import (  # noqa: E402,F401  (re-exported)
    BUILTIN_CONFIGS, RETIRED_KEYS, apply_overrides, builtin_configs, config_path, dump,
    from_dict, load, replace, to_dict)
