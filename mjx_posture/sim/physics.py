"""One physics step of the musculoskeletal model on MJX, and a control step of several.

MJX's own ``forward`` is split at the point where actuator inputs are read, so that the
muscles see this step's tendon lengths and velocities (no one-step lag, which would
pump energy into the stiff tendons):

    fwd_position, fwd_velocity -> muscle tendon forces + passive joint limits
    -> contact forces (Hunt-Crossley, or MuJoCo's constraint solve)
    -> linearly implicit Euler: (M + dt C + dt^2 K) qacc = f, semi-implicit positions
    -> activation and fibre-length updates (implicit, see :mod:`mjx_posture.sim.muscle`).
"""

from __future__ import annotations

import typing
from typing import Literal

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct
from mujoco import mjx
from mujoco.mjx._src import smooth as mjx_smooth
from mujoco.mjx._src import support as mjx_support

from mjx_posture.config import RigidBody
from mjx_posture.sim import contact as hc
from mjx_posture.sim import kinematics as kin
from mjx_posture.sim.contraction import contract
from mjx_posture.sim import model_facts as F
from mjx_posture.sim import muscle as mus
from mjx_posture.sim import rigid_body as rb
from mjx_posture.sim.model import ModelInfo

# CoordinateLimitForce constants in SI (OpenSim's are per degree).
LIMIT_K = F.LIMIT_STIFFNESS_PER_DEG * 180.0 / np.pi  # N m / rad
LIMIT_D = F.LIMIT_DAMPING_PER_DEG * 180.0 / np.pi  # N m s / rad
LIMIT_TRANSITION = np.deg2rad(F.LIMIT_TRANSITION_DEG)


@struct.dataclass
class MuscleState:
    activation: jax.Array  # (22,) state a (the force uses max(a, 0.01))
    fibre_length: jax.Array  # (22,) m; unused (kept equal to rigid length) for rigid tendons


def step_up(x):
    """SimTK's quintic step: 0 at x <= 0, 1 at x >= 1, C2 in between."""
    x = jnp.clip(x, 0.0, 1.0)
    return x * x * x * (10.0 + x * (6.0 * x - 15.0))


def limit_torques(q, qd, lo, hi):
    """OpenSim CoordinateLimitForce generalised forces (N m) for angles ``q`` (rad)."""
    s_hi = step_up((q - hi) / LIMIT_TRANSITION)
    s_lo = step_up((lo - q) / LIMIT_TRANSITION)
    return LIMIT_K * (s_hi * (hi - q) + s_lo * (lo - q)) - LIMIT_D * (s_hi + s_lo) * qd


def limit_forces(info: ModelInfo, d: mjx.Data, nv: int):
    """Generalised passive joint-limit forces and their stiffness and damping.

    Returns (tau (nv,), k (nv,), c (nv,)) with k = -d tau / dq and c = -d tau / dqdot
    (all joints are scalar: qpos index = dof), for the linearly implicit step.
    """
    dofs = info.limit_dofs
    q, qd = d.qpos[dofs], d.qvel[dofs]
    lo, hi = info.limit_lo, info.limit_hi
    tau, dtau_dq = jax.jvp(lambda x: limit_torques(x, qd, lo, hi), (q,), (jnp.ones_like(q),))
    c = LIMIT_D * (step_up((q - hi) / LIMIT_TRANSITION) + step_up((lo - q) / LIMIT_TRANSITION))
    return tuple(place(x, dofs, nv) for x in (tau, jnp.maximum(-dtau_dq, 0.0), c))


def place(values: jax.Array, index, n: int) -> jax.Array:
    """``zeros(n).at[index].set(values)`` for a static ``index``, as a concatenation (a
    GPU fuses it with its neighbours; the scatter is a kernel of its own)."""
    where = {int(i): k for k, i in enumerate(np.asarray(index))}
    zero = jnp.zeros((), values.dtype)
    return jnp.stack([values[where[i]] if i in where else zero for i in range(n)])


def tendon_forces_and_slopes(tendon: str, d: mjx.Data, ms: MuscleState, p: mus.MuscleParams):
    """Tension (N) and its slopes dF/dL (N/m) and dF/dLdot (N s/m), each (22,).

    The elastic tendon's force depends on lengths only, and its fibre is integrated
    implicitly on its own; its slopes are left out (the step stays explicit in it, which
    is stable at 1 ms: the tendons' stiffness on the lightest segment, the foot, gives
    dt * omega ~ 0.3). The rigid tendon's force-velocity curve is a damper of up to
    ~1e5 N s/m on the soleus, which explicit Euler cannot take at 1 ms (the ankle rings
    at the step period and the force swings negative): its slopes enter the implicit step.
    """
    length, speed = d.ten_length, d._impl.ten_velocity
    if tendon == "elastic":
        force = mus.elastic_tendon_force(length, ms.fibre_length, p)
        return force, jnp.zeros_like(force), jnp.zeros_like(force)

    def f(L, v):
        return mus.rigid_tendon_force(L, v, ms.activation, p)

    one = jnp.ones_like(length)
    force, dF_dL = jax.jvp(lambda L: f(L, speed), (length,), (one,))
    dF_dv = jax.jvp(lambda v: f(length, v), (speed,), (one,))[1]
    # Only the dissipative / restoring parts: a negative slope (descending force-length
    # limb) would make the step matrix indefinite, and explicit treatment of it is stable.
    return force, jnp.maximum(dF_dL, 0.0), jnp.maximum(dF_dv, 0.0)


def physics_step(m: mjx.Model, info: ModelInfo, p: mus.MuscleParams,
                 tendon: Literal["elastic", "rigid"], d: mjx.Data, ms: MuscleState,
                 excitation: jax.Array, spheres: hc.Spheres | None = None,
                 floor_normal: jax.Array | None = None, rigid_body: RigidBody = "auto"):
    """Advance physics and muscles by one timestep ``m.opt.timestep``.

    With ``spheres`` the feet touch the floor through the Hunt-Crossley law
    (:mod:`mjx_posture.sim.contact`, MuJoCo contacts must be disabled in ``m``); without,
    through MuJoCo's own soft contacts (the MJCF pairs).

    Velocities advance by linearly implicit Euler: the stiff force laws (Hunt-Crossley
    normal stiffness and dissipation, regularised friction, the CoordinateLimitForces,
    the rigid tendon's force-velocity damping) enter through their stiffness K and
    damping C, and ``(M + dt C + dt^2 K) dv = dt f`` replaces ``M dv = dt f``. This is
    first-order like explicit Euler and agrees with it as dt -> 0, but stays stable where
    explicit Euler rings and blows up (friction under a heel loaded on an incline,
    the rigid tendon). Positions then advance with the new velocities (semi-implicit).
    With MuJoCo contacts the constraint forces come from MuJoCo's solver and the
    correction is applied as MuJoCo's ``implicitfast`` does.

    ``rigid_body`` picks the kinematics, inertia and bias forces and the contact points'
    Jacobians under the Hunt-Crossley step (one of :data:`RIGID_BODIES`, the env's
    ``rigid_body``): the model's joint tree unrolled, MJX's generic functions, or
    (``auto``) the one :func:`resolve_rigid_body` picks.

    Returns the new (data, muscle state), the tendon forces that acted (N) and the
    (2, 3) ground reaction force on the right and left foot (N, world frame).
    """
    dt = m.opt.timestep
    tree = pipeline_tree(info, rigid_body)
    if spheres is None:
        d = mjx.fwd_position(m, d)
        d = mjx.fwd_velocity(m, d)
    else:
        d = _smooth_dynamics(m, d, tree)
    force, dF_dL, dF_dv = tendon_forces_and_slopes(tendon, d, ms, p)
    qfrc, k_lim, c_lim = limit_forces(info, d, m.nv)
    ten_J = d._impl.ten_J
    # Step matrix: M + dt C + dt^2 K, with the tendons' and limits' parts.
    step_m = (mjx_support.full_m(m, d) + jnp.diag(dt * c_lim + dt * dt * k_lim)
              + contract("tv,t,tw->vw", ten_J, dt * dF_dv + dt * dt * dF_dL, ten_J))
    if spheres is None:
        d = d.replace(ctrl=-force, qfrc_applied=qfrc)
        d = mjx.fwd_actuation(m, d)
        d = mjx.fwd_acceleration(m, d)
        d = mjx.solve(m, d)
        grf = foot_grf(info, m, d)
        total = d.qfrc_smooth + d.qfrc_constraint
        qacc = spd_solve(step_m, total)
        d = d.replace(qacc=qacc)
    else:
        c = hc.sphere_forces_and_slopes(m, d, spheres, floor_normal,
                                        generic_jacobians=tree is None)
        # Tendon tension pulls along -dL/dq: the actuator transmission, done directly.
        qfrc = qfrc + c.qfrc - contract("tv,t->v", ten_J, force)
        qfrc_smooth = qfrc - d.qfrc_bias
        step_m = step_m + hc.step_matrix(c, dt)
        qacc = spd_solve(step_m, qfrc_smooth)
        d = d.replace(ctrl=-force, qfrc_applied=qfrc, qfrc_smooth=qfrc_smooth,
                      qacc_smooth=qacc, qacc=qacc)
        grf = contract("fi,ik->fk", np.eye(2, dtype=np.float32)[spheres.foot].T, c.force)
    # The MTU length the fibre step sees is where the new velocities take it.
    mtu_next = d.ten_length + dt * contract("tv,v->t", ten_J, d.qvel + dt * d.qacc)
    d = euler(m, d)
    act = mus.activation_step(excitation, ms.activation, dt, p)
    if tendon == "elastic":
        fibre = mus.fibre_step(mtu_next, ms.fibre_length, act, dt, p)
    else:
        fibre = mus.fibre_from_mtu_rigid(mtu_next, p)
    return d, MuscleState(act, fibre), force, grf


def euler(m: mjx.Model, d: mjx.Data) -> mjx.Data:
    """``mjx.euler`` (semi-implicit: velocities with ``d.qacc``, then positions with the
    new velocities), written elementwise where the model allows it: only hinge and slide
    joints (qpos and qvel match index for index), no actuator states, and Euler's
    implicit joint damping disabled (this model's MJCF sets all three). MJX integrates
    positions joint by joint, gathering each joint's entries; on a GPU that gather reads
    the loop-carried qpos and qvel while the step writes them, so XLA copies both buffers
    in every physics step (two of the substep loop's ~90 kernels). The same arithmetic
    (``tests/test_physics.py``); any other model takes ``mjx.euler``."""
    eulerdamp_off = bool(int(m.opt.disableflags) & int(mujoco.mjtDisableBit.mjDSBL_EULERDAMP))
    if m.na or not eulerdamp_off or not np.isin(np.asarray(m.jnt_type), (kin._HINGE, kin._SLIDE)).all():
        return mjx.euler(m, d)
    dt = m.opt.timestep
    qvel = d.qvel + d.qacc * dt
    return d.replace(qvel=qvel, qpos=d.qpos + dt * qvel, time=d.time + dt, qacc_warmstart=d.qacc)


def spd_solve(a: jax.Array, b: jax.Array) -> jax.Array:
    """x with a x = b, for the symmetric positive definite step matrix ``a`` (n, n).

    A Cholesky solve, whichever is faster where the program runs: on a CPU the library's
    (LAPACK), elsewhere :func:`unrolled_spd_solve`. On the 2-core CPU the unrolled one
    compiles 9-11 s longer per program that holds the step and runs as fast at 256 envs
    and 20-50 % slower at 1-16 (BENCHMARKS.md); on an H100 it is the faster one.
    """
    return jax.lax.platform_dependent(a, b, cpu=library_spd_solve, default=unrolled_spd_solve)


def library_spd_solve(a: jax.Array, b: jax.Array) -> jax.Array:
    """The library Cholesky solve (LAPACK on a CPU; a batched potrf and two triangular
    solves on a GPU)."""
    return jax.scipy.linalg.cho_solve(jax.scipy.linalg.cho_factor(a), b)


def unrolled_spd_solve(a: jax.Array, b: jax.Array) -> jax.Array:
    """Cholesky, unrolled into scalar elementwise ops. For the 14 x 14 step matrix this
    fuses into a few kernels on a GPU where the library call costs a batched potrf and two
    triangular solves per physics step: +7 % env steps/s at 4096 envs and +11 % at 16384
    on an H100 (``benchmarks/profile_step.py``), at the same accuracy.
    """
    n = a.shape[-1]
    low = [[None] * n for _ in range(n)]
    inv = [None] * n
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s = s - low[j][k] * low[j][k]
        low[j][j] = jnp.sqrt(s)
        inv[j] = 1.0 / low[j][j]
        for i in range(j + 1, n):
            t = a[i, j]
            for k in range(j):
                t = t - low[i][k] * low[j][k]
            low[i][j] = t * inv[j]
    y = [None] * n
    for i in range(n):
        t = b[i]
        for k in range(i):
            t = t - low[i][k] * y[k]
        y[i] = t * inv[i]
    x = [None] * n
    for i in reversed(range(n)):
        t = y[i]
        for k in range(i + 1, n):
            t = t - low[k][i] * x[k]
        x[i] = t * inv[i]
    return jnp.stack(x)


def _smooth_dynamics(m: mjx.Model, d: mjx.Data, tree: kin.Tree | None) -> mjx.Data:
    """MJX's fwd_position + fwd_velocity, less what this model never uses, specialised
    to its joint tree: kinematics and tendons unrolled (:mod:`mjx_posture.sim.kinematics`),
    inertia and bias forces with static ancestry tables (:mod:`mjx_posture.sim.rigid_body`).
    With ``tree=None``, MJX's own generic functions for the same passes.

    Valid when there are no MuJoCo contacts or other constraints, no joint or tendon
    springs, damping or armature, no cameras and no actuators of MuJoCo's own (the
    muscles' forces are applied through the tendon Jacobian by ``physics_step``):
    ``tests/test_physics.py`` checks it against the full pipeline. Skips collision,
    constraint assembly, passive forces, actuator transmission, the tendon-armature
    bias (whose tendon Jacobian time derivative is the most expensive item there) and
    the factorisation of M (``physics_step`` factors its implicit step matrix instead).
    """
    if tree is None:
        d = mjx_smooth.kinematics(m, d)
        d = mjx_smooth.com_pos(m, d)
        d = mjx_smooth.tendon(m, d)
        d = mjx_smooth.crb(m, d)
        d = d.tree_replace({"_impl.ten_velocity": contract("tv,v->t", d._impl.ten_J, d.qvel)})
        d = mjx_smooth.com_vel(m, d)
        return mjx_smooth.rne(m, d)
    d = kin.kinematics(m, d, tree)
    d = rb.com_pos(m, d, tree)
    d = kin.tendon(m, d, tree, constants=False)  # set at reset (PostureEnv's template)
    d = rb.crb(m, d, tree)
    d = d.tree_replace({"_impl.ten_velocity": contract("tv,v->t", d._impl.ten_J, d.qvel)})
    d = rb.com_vel(m, d, tree)
    return rb.rne(m, d, tree)


def contact_forces_world(m: mjx.Model, d: mjx.Data) -> jax.Array:
    """(ncon, 3) contact force on the foot, world frame (N), from the last solve.

    Each pair is (floor, sphere), so MuJoCo's contact force (on geom2, normal from geom1
    to geom2) is the force on the foot."""
    ncon = d._impl.contact.dist.shape[0]
    return jnp.stack([mjx_support.contact_force(m, d, i, to_world_frame=True)[:3]
                      for i in range(ncon)])


def foot_grf(info: ModelInfo, m: mjx.Model, d: mjx.Data) -> jax.Array:
    """(2, 3) ground reaction force on the right and left foot (N, world frame)."""
    f = contact_forces_world(m, d)
    onehot = jnp.asarray(np.eye(2)[info.foot_of_contact].T, f.dtype)  # (2, ncon)
    return onehot @ f


RIGID_BODIES = typing.get_args(RigidBody)  # the config's choices, named once


def resolve_rigid_body(rigid_body: RigidBody) -> Literal["tree", "mjx"]:
    """The pipeline ``rigid_body`` stands for: ``auto`` is the joint tree on every backend.
    On a CPU it compiles 3-4x faster than MJX's pipeline at the same speed; on a GPU, with
    its products traced as fused elementwise forms (:mod:`mjx_posture.sim.contraction`),
    it steps 11-26 % faster at 1024-8192 envs and 6 % slower at 16384 (an H200, one warm
    machine), 16 % faster at 4096 and 27 % slower at 16384 on an H100 (BENCHMARKS.md):
    from 16384 envs per GPU, ask for ``mjx``. ``auto`` cannot see the batch, which the
    caller's ``vmap`` sets."""
    if rigid_body not in RIGID_BODIES:
        raise ValueError(f"rigid_body must be one of {list(RIGID_BODIES)} (got {rigid_body!r})")
    return "tree" if rigid_body == "auto" else rigid_body


def pipeline_tree(info, rigid_body: RigidBody):
    """The joint tree the kinematics and dynamics run on: ``info.tree`` for the ``tree``
    pipeline, None (MJX's generic functions) for ``mjx``; ``auto`` resolved first."""
    return info.tree if resolve_rigid_body(rigid_body) == "tree" else None


# The solves by name, for benchmarks that force one (``--solver``); "auto" is spd_solve.
SPD_SOLVES = dict(auto=spd_solve, unrolled=unrolled_spd_solve, lapack=library_spd_solve)
