"""Physics step pieces: passive joint limits, Hunt-Crossley contact, the lean pipeline."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from mjx_posture.sim import contact as hc
from mjx_posture.sim import model as M
from mjx_posture.sim import physics

# OpenSim 4.6 CoordinateLimitForce::calcLimitForce for KneeLimit_r (limits -140..0 deg,
# 20 N m/deg, 0.25 N m s/deg, 10 deg transition): (angle deg, speed rad/s) -> N m.
OPENSIM_KNEE_LIMIT = [(-150, 0.0, 200.0), (-150, 1.0, 185.6760551217297),
                      (-145, 0.0, 50.0), (-145, 1.0, 42.8380275608653),
                      (-141, 0.0, 0.1712), (-141, 1.0, 0.04858703184200572),
                      (-135, 1.0, 0.0), (-5, 1.0, 0.0), (2, 0.0, -2.3168),
                      (2, 1.0, -3.146442887349433), (9, 1.0, -192.66053191011252),
                      (15, 1.0, -314.3239448782706)]


def test_limit_torques_match_opensim():
    lo, hi = np.deg2rad(-140.0), np.deg2rad(0.0)
    for deg, qd, ref in OPENSIM_KNEE_LIMIT:
        tau = float(physics.limit_torques(jnp.deg2rad(deg), qd, lo, hi))
        assert tau == pytest.approx(ref, rel=1e-4, abs=1e-4), (deg, qd)  # float32


@pytest.fixture(scope="module")
def models():
    m_hc = M.load_mj_model()
    return m_hc, mjx.put_model(m_hc)


def random_data(m, seed=0):
    rng = np.random.default_rng(seed)
    d = mujoco.MjData(m)
    d.qpos[:] = m.qpos0 + rng.uniform(-0.3, 0.3, m.nq)
    d.qpos[1] = 0.93
    d.qvel[:] = rng.uniform(-1, 1, m.nv)
    return d


def test_hunt_crossley_static_law(models):
    m, mx = models
    sp = hc.spheres(m)
    d = mujoco.MjData(m)
    d.qpos[:] = m.qpos0
    d.qpos[1] = 0.93  # 1 cm lower than the default pose: every sphere penetrates
    mujoco.mj_forward(m, d)
    dx = mjx.put_data(m, d)
    _, force, depth = hc.sphere_forces(mx, dx, sp, jnp.array([0.0, 0.0, 1.0]))
    depth, force = np.asarray(depth), np.asarray(force)
    assert np.all(depth > 0)
    # f = 4/3 k x sqrt(R k x), k = (5e5)^(2/3) / 2  ~=  2.357e5 sqrt(R) x^1.5 (no motion).
    k = 5e5 ** (2 / 3) / 2
    expect = 4 / 3 * k * depth * np.sqrt(sp.radius * k * depth)
    np.testing.assert_allclose(force[:, 2], expect, rtol=1e-4)
    np.testing.assert_allclose(force[:, :2], 0.0, atol=1e-3)
    assert 2.35e5 < 4 / 3 * k ** 1.5 < 2.36e5


def test_hunt_crossley_dissipation_and_friction(models):
    m, mx = models
    sp = hc.spheres(m)
    d = mujoco.MjData(m)
    d.qpos[:] = m.qpos0
    d.qpos[1] = 0.93
    mujoco.mj_forward(m, d)
    up = jnp.array([0.0, 0.0, 1.0])
    f0 = np.asarray(hc.sphere_forces(mx, mjx.put_data(m, d), sp, up)[1])
    d.qvel[1] = -0.2  # sinking: more force (1 + 1.5 c v)
    f_down = np.asarray(hc.sphere_forces(mx, mjx.put_data(m, d), sp, up)[1])
    np.testing.assert_allclose(f_down[:, 2], f0[:, 2] * (1 + 1.5 * 0.2), rtol=1e-4)
    d.qvel[1] = 0.0
    d.qvel[0] = 0.5  # sliding forward faster than the 0.1 m/s transition: full Coulomb
    f_slide = np.asarray(hc.sphere_forces(mx, mjx.put_data(m, d), sp, up)[1])
    np.testing.assert_allclose(f_slide[:, 0], -0.8 * f_slide[:, 2], rtol=1e-4)
    d.qvel[0] = 0.05  # half the transition velocity: half the friction
    f_slow = np.asarray(hc.sphere_forces(mx, mjx.put_data(m, d), sp, up)[1])
    np.testing.assert_allclose(f_slow[:, 0], -0.4 * f_slow[:, 2], rtol=1e-4)


def test_inclined_plane_normal():
    n = np.asarray(hc.plane_normal(jnp.deg2rad(10.0), 0.0))
    assert np.linalg.norm(n) == pytest.approx(1.0)
    assert n[0] < 0 and n[1] == pytest.approx(0.0)  # toes-up slope faces backwards
    n = np.asarray(hc.plane_normal(0.0, jnp.deg2rad(10.0)))
    assert n[1] < 0 and n[0] == pytest.approx(0.0)  # left side up faces right (-y)
    from mjx_posture.sim.env import floor_quat

    for fwd, lat in [(0.1, 0.0), (0.0, -0.15), (0.12, 0.08)]:
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, np.asarray(floor_quat(jnp.asarray(fwd), jnp.asarray(lat)), float))
        np.testing.assert_allclose(R.reshape(3, 3)[:, 2], np.asarray(hc.plane_normal(fwd, lat)),
                                   atol=1e-6)


def test_lean_pipeline_equals_mjx_forward(models):
    """The trimmed smooth dynamics give MJX's own tendon kinematics and bias forces."""
    m, mx = models
    d = mjx.put_data(m, random_data(m))
    f = jnp.linspace(10.0, 500.0, 22)

    @jax.jit  # one program for the three (on 2 cores ~20 s to compile, three: ~40 s)
    def run(d):
        full = mjx.fwd_velocity(mx, mjx.fwd_position(mx, d))
        lean = physics._smooth_dynamics(mx, d, M.make_info(m).tree)
        act = mjx.fwd_actuation(mx, mjx.fwd_position(mx, d.replace(ctrl=-f)))
        return full, lean, act

    full, lean, act = run(d)
    for name in ("ten_length", "qfrc_bias", "xpos", "subtree_com"):
        np.testing.assert_allclose(np.asarray(getattr(lean, name)), np.asarray(getattr(full, name)),
                                   rtol=1e-5, atol=1e-5, err_msg=name)
    np.testing.assert_allclose(np.asarray(lean._impl.ten_velocity),
                               np.asarray(full._impl.ten_velocity), atol=1e-5)
    # Tendon forces through -J^T f equal MuJoCo's actuator transmission.
    np.testing.assert_allclose(np.asarray(-lean._impl.ten_J.T @ f), np.asarray(act.qfrc_actuator),
                               rtol=1e-4, atol=1e-3)


def test_contact_gradient_is_finite_with_a_foot_off_the_floor(models):
    """Reverse mode through the Hunt-Crossley law: the sqrt of a zero depth has an
    infinite slope, and a sphere clear of the floor once made every gradient NaN (the
    analytic policy gradients of mjx_posture.learn.apg need them finite)."""
    m, mx = models
    sp = hc.spheres(m)
    d = mujoco.MjData(m)
    d.qpos[:] = m.qpos0
    up = jnp.array([0.0, 0.0, 1.0])
    d.qpos[1] = 0.93
    mujoco.mj_forward(m, d)
    depth = np.asarray(hc.sphere_forces(mx, mjx.put_data(m, d), sp, up)[2])
    d.qpos[1] += depth.mean()  # lifted so that the deeper spheres touch and the others do not
    mujoco.mj_forward(m, d)
    dx = mjx.put_data(m, d)
    depth = np.asarray(hc.sphere_forces(mx, dx, sp, up)[2])
    assert np.any(depth > 0) and np.any(depth < 0)
    tree = M.make_info(m).tree

    def total(qpos):
        d = physics._smooth_dynamics(mx, dx.replace(qpos=qpos), tree)
        c = hc.sphere_forces_and_slopes(mx, d, sp, up)
        return jnp.sum(c.qfrc) + jnp.sum(c.k_normal)

    g = np.asarray(jax.jit(jax.grad(total))(dx.qpos))
    assert np.all(np.isfinite(g)) and np.any(g != 0)


def test_fibre_step_slope_is_the_implicit_steps_own(env, step1):
    """The fibre step's slope in its start length is implicit Euler's, 1 / (1 - dt v'(l1)),
    in forward and reverse mode, also where its 4 unrolled float32 iterations took a
    bisection step: 31 steps into the clone's standing, a hip muscle's unrolled slope was
    1.12 against the step's 0.43, which compounded into gradients of 1e16 over 0.5 s."""
    from mjx_posture.learn.actor_controller import ActorController
    from mjx_posture.sim import muscle as mus

    ctrl, _, _ = ActorController.load("pretrained:clone_es")
    act = jax.jit(lambda o: ctrl.policy(ctrl.init(), None, o))
    s = env.reset(jax.random.PRNGKey(0))
    for _ in range(31):
        s = step1(s, act(s.obs))
    p, dt = env.params, float(env.mjx_model.opt.timestep)
    tree = env.info.tree
    L = jax.jit(lambda d: physics._smooth_dynamics(env.mjx_model, d, tree).ten_length)(s.data)
    a = mus.activation_step(act(s.obs), s.muscle.activation, dt, p)
    l0 = s.muscle.fibre_length
    step = jax.jit(lambda l: mus.fibre_step(L, l, a, dt, p))
    l1 = step(l0)
    ones = jnp.ones_like(l0)
    slope = jax.jvp(step, (l0,), (ones,))[1]  # elementwise: the diagonal
    dv_dl = jax.jvp(lambda l: mus.fibre_velocity(L, l, a, p), (l1,), (ones,))[1]
    np.testing.assert_allclose(np.asarray(slope), np.asarray(1.0 / (1.0 - dt * dv_dl)), rtol=2e-3)  # float32
    back = jax.grad(lambda l: jnp.sum(step(l)))(l0)
    np.testing.assert_allclose(np.asarray(back), np.asarray(slope), rtol=1e-6)


def test_both_cholesky_solves_agree_with_numpy():
    """spd_solve runs LAPACK's on a CPU and the unrolled one on a GPU: the same x, batched."""
    rng = np.random.default_rng(3)
    a = rng.normal(size=(5, 14, 14))
    a = a @ np.swapaxes(a, 1, 2) + 14 * np.eye(14)
    b = rng.normal(size=(5, 14))
    want = np.linalg.solve(a, b[..., None])[..., 0]
    for solve in (physics.spd_solve, physics.unrolled_spd_solve, physics.library_spd_solve):
        got = jax.jit(jax.vmap(solve))(jnp.asarray(a, jnp.float32), jnp.asarray(b, jnp.float32))
        np.testing.assert_allclose(np.asarray(got), want, rtol=1e-4, atol=1e-5,
                                   err_msg=solve.__name__)


FREE_BODY = """<mujoco><worldbody><body><freejoint/><geom size="0.1" mass="1"/></body>
<body pos="0 0 1"><joint type="ball"/><geom size="0.1" mass="1"/></body></worldbody></mujoco>"""


def test_elementwise_euler_is_mjx_euler(models):
    """physics.euler writes MJX's semi-implicit Euler elementwise for this model (hinge
    and slide joints only, no actuator states, Euler damping off): the same bits. A model
    it does not fit (free and ball joints: quaternions) takes mjx.euler itself."""
    m, mx = models
    d = mjx.put_data(m, random_data(m, seed=4))
    d = d.replace(qacc=jnp.asarray(np.random.default_rng(5).uniform(-50, 50, m.nv), jnp.float32))
    got, want = jax.jit(physics.euler)(mx, d), jax.jit(mjx.euler)(mx, d)
    for f in ("qpos", "qvel", "time", "qacc_warmstart", "act"):
        np.testing.assert_array_equal(np.asarray(getattr(got, f)), np.asarray(getattr(want, f)), err_msg=f)
    m_free = mujoco.MjModel.from_xml_string(FREE_BODY)
    mx_free = mjx.put_model(m_free)
    d_free = jax.jit(mjx.forward)(mx_free, mjx.put_data(m_free, mujoco.MjData(m_free))).replace(
        qvel=jnp.linspace(-1.0, 1.0, m_free.nv), qacc=jnp.linspace(2.0, -2.0, m_free.nv))
    got, want = jax.jit(physics.euler)(mx_free, d_free), jax.jit(mjx.euler)(mx_free, d_free)
    np.testing.assert_array_equal(np.asarray(got.qpos), np.asarray(want.qpos))
    assert abs(float(jnp.linalg.norm(got.qpos[3:7])) - 1.0) < 1e-6  # a unit quaternion, not qpos + dt qvel
