"""Thelen-2003 curves and dynamics against independent evaluations of the formulas."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_posture.sim import muscle as M
from mjx_posture.modeltools import osim_kinematics as K


@pytest.fixture(scope="module", autouse=True)
def x64():
    """Float64 for these formula checks only (the rest of the suite runs float32)."""
    with jax.enable_x64(True):
        yield


@pytest.fixture(scope="module")
def p():
    return M.default_params(jnp.float64)


def np_(x):
    return np.asarray(x, dtype=float)


# --- the formulas as Thelen (2003) and OpenSim's Thelen2003Muscle state them ---------
def ref_fal(l):
    return np.exp(-((l - 1.0) ** 2) / 0.45)


def ref_fpe(l, kpe, e0):
    return np.where(l > 1.0, (np.exp(kpe * (l - 1.0) / e0) - 1.0) / (np.exp(kpe) - 1.0), 0.0)


def ref_fse(strain, e0):
    e3 = math.e ** 3
    e_toe = 99.0 * e0 * e3 / (166.0 * e3 - 67.0)  # ~0.609 e0
    k_lin = 0.67 / (e0 - e_toe)  # ~1.712 / e0
    toe = 0.33 / (math.exp(3.0) - 1.0) * (np.exp(3.0 * strain / e_toe) - 1.0)
    return np.where(strain > e_toe, k_lin * (strain - e_toe) + 0.33, np.where(strain > 0, toe, 0.0))


def ref_dlce(a, fal, fm, af=0.25, flen=1.4):
    """Thelen 2003 eqs. 6-7 inside the valid force range (normalised velocity)."""
    afl = a * fal
    b = np.where(fm <= afl, afl + fm / af, (2 + 2 / af) * (afl * flen - fm) / (flen - 1))
    return (0.25 + 0.75 * a) * (fm - afl) / b


def test_muscle_table_order_and_values(p):
    gastroc = K.MUSCLE_NAMES.index("gastroc_r")
    assert float(p.fmax[gastroc]) == pytest.approx(4690.57377)
    assert float(p.l_slack[gastroc]) / float(p.l_opt[gastroc]) > 7  # why elasticity matters
    assert float(p.e0_tendon[gastroc]) == 0.1
    rf = K.MUSCLE_NAMES.index("rect_fem_l")
    assert (float(p.k_pe[rf]), float(p.e0_muscle[rf])) == (9.0, 1.0)
    # The pennation limit acos(0.1) sets the shortest fibre, as OpenSim reports it.
    assert float(p.l_min[gastroc]) == pytest.approx(0.014986075448, rel=1e-9)


def test_force_length_curves(p):
    l = np.linspace(0.3, 1.9, 41)
    np.testing.assert_allclose(np_(M.fal(jnp.asarray(l), p)), ref_fal(l), rtol=1e-12)
    for i in range(22):
        pi = jax.tree_util.tree_map(lambda x: x[i] if getattr(x, "shape", ()) == (22,) else x, p)
        np.testing.assert_allclose(np_(M.fpe(jnp.asarray(l), pi)),
                                   ref_fpe(l, float(p.k_pe[i]), float(p.e0_muscle[i])), rtol=1e-12,
                                   atol=1e-15)


@pytest.mark.parametrize("e0", [0.049, 0.1])
def test_tendon_force_strain(p, e0):
    pi = p.replace(e0_tendon=jnp.asarray(e0))
    strain = np.linspace(-0.02, 2.0 * e0, 57)
    np.testing.assert_allclose(np_(M.fse(jnp.asarray(strain), pi)), ref_fse(strain, e0), rtol=1e-12,
                               atol=1e-15)
    assert float(M.fse(jnp.asarray(e0), pi)) == pytest.approx(1.0, abs=1e-12)  # Fmax at e0


def test_force_velocity_matches_thelen_and_inverts(p):
    rng = np.random.default_rng(0)
    a = rng.uniform(0.01, 1.0, 200)
    fal = rng.uniform(0.2, 1.0, 200)
    ratio = rng.uniform(0.01, 0.94 * 1.4, 200)  # inside OpenSim's non-extrapolated range
    fm = ratio * a * fal
    v = np_(M.dlce_norm(jnp.asarray(a), jnp.asarray(fal), jnp.asarray(fm), p))
    np.testing.assert_allclose(v, ref_dlce(a, fal, fm), rtol=1e-10, atol=1e-14)
    # fv is the exact inverse, also in the linearly extrapolated regions.
    ratio = rng.uniform(-0.5, 1.8, 200)
    v = M.dlce_norm(jnp.asarray(a), jnp.asarray(fal), jnp.asarray(ratio * a * fal), p)
    np.testing.assert_allclose(np_(M.fv(v, jnp.asarray(a), p)), ratio, rtol=1e-9, atol=1e-12)
    assert float(M.fv(jnp.asarray(0.0), 0.5, p)) == pytest.approx(1.0)
    # Concentric asymptote: fv = 0 at v = -(0.25 + 0.75 a) vmax.
    assert float(M.fv(jnp.asarray(-(0.25 + 0.75 * 0.5)), 0.5, p)) == pytest.approx(0.0, abs=1e-12)


def closed_form_time(a0, a, u, tau_a=0.01, tau_d=0.04):
    """Time for OpenSim 4's activation ODE to go from a0 to a under constant excitation u."""
    if u > a0:
        return tau_a * (-(0.5 + 1.5 * u) * np.log((u - a) / (u - a0)) - 1.5 * (a - a0))
    k = 0.5 + 1.5 * u
    return tau_d / k * (np.log(np.abs(u - a0) / np.abs(u - a)) + np.log((0.5 + 1.5 * a) / (0.5 + 1.5 * a0)))


@pytest.mark.parametrize("u,a0", [(1.0, 0.05), (0.6, 0.1), (0.0, 0.05), (0.2, 0.9)])
def test_activation_step_input_matches_closed_form(p, u, a0):
    dt = 1e-4
    a = jnp.full((22,), a0)
    step = jax.jit(lambda a: M.activation_step(jnp.asarray(u), a, dt, p))
    t = 0.0
    for k in range(1, 301):
        a = step(a)
        if k % 50 == 0:
            t = k * dt
            ak = float(a[0])
            assert closed_form_time(a0, ak, u) == pytest.approx(t, rel=2e-3), (k, ak)
    # Large steps never overshoot the excitation and stay in [0, 1].
    big = np_(M.activation_step(jnp.asarray(u), jnp.full((22,), a0), 0.5, p))
    assert np.all((big >= min(u, a0) - 1e-12) & (big <= max(u, a0) + 1e-12))


def test_activation_used_for_force_is_clamped(p):
    assert np.all(np_(M.force_activation(jnp.zeros(22), p)) == 0.01)
    big = np_(M.activation_step(jnp.full(22, 1.7), jnp.zeros(22), 10.0, p))
    assert np.all(big <= 1.0)  # excitations are clipped to [0, 1]


# OpenSim 4.6 equilibrateMuscles() at the default pose with a = 0.05 (fibre length m,
# tendon force N), measured with the real OpenSim on the published model.
OPENSIM_EQUILIBRIUM = {"abd_r": (0.077523, 219.661), "hamstrings_r": (0.063559, 194.300),
                       "gastroc_r": (0.057203, 273.018), "soleus_r": (0.044948, 370.006),
                       "vasti_r": (0.078908, 436.794)}


def test_equilibrium_matches_opensim(p):
    L = jnp.asarray(K.mtu_lengths(dict(K.DEFAULT_POSE)))
    lf = M.equilibrium_fibre_length(L, 0.05, p)
    Ft = M.elastic_tendon_force(L, lf, p)
    for name, (l_ref, f_ref) in OPENSIM_EQUILIBRIUM.items():
        i = K.MUSCLE_NAMES.index(name)
        assert float(lf[i]) == pytest.approx(l_ref, abs=2e-6), name
        assert float(Ft[i]) == pytest.approx(f_ref, abs=0.01), name
    v = np_(M.fibre_velocity(L, lf, jnp.full(22, 0.05), p))
    assert np.max(np.abs(v)) < 1e-6  # at equilibrium the fibre does not move


def test_implicit_fibre_step_accurate_and_stable(p):
    """Implicit Euler (1 ms) tracks a fine reference; at 10 ms it stays bounded."""
    L = jnp.asarray(K.mtu_lengths(dict(K.DEFAULT_POSE)))
    l0 = M.equilibrium_fibre_length(L, 0.05, p)

    def simulate(dt, T=0.2):
        a, l = jnp.full(22, 0.05), l0
        u = jnp.where(jnp.arange(22) % 2 == 0, 1.0, 0.0)  # half the muscles switch on

        def body(_, c):
            a, l = c
            a = M.activation_step(u, a, dt, p)
            return a, M.fibre_step(L, l, a, dt, p)

        a, l = jax.lax.fori_loop(0, int(round(T / dt)), body, (a, l))
        return np_(M.elastic_tendon_force(L, l, p))

    fine = simulate(2e-5)
    coarse = simulate(1e-3)
    np.testing.assert_allclose(coarse, fine, rtol=5e-3, atol=2.0)
    huge = simulate(1e-2)
    assert np.all(np.isfinite(huge)) and np.all(huge >= 0)
    np.testing.assert_allclose(huge, fine, rtol=0.1, atol=20.0)


def test_rigid_tendon_is_isometric_force_at_rest(p):
    L = jnp.asarray(K.mtu_lengths(dict(K.DEFAULT_POSE)))
    a = jnp.full(22, 0.5)
    F0 = np_(M.rigid_tendon_force(L, jnp.zeros(22), a, p))
    l = np_(M.fibre_from_mtu_rigid(L, p))
    cos_a = np.sqrt(1 - (np_(p.height) / l) ** 2)
    ln = l / np_(p.l_opt)
    expect = np_(p.fmax) * (0.5 * ref_fal(ln) + ref_fpe(ln, np_(p.k_pe), np_(p.e0_muscle))) * cos_a
    np.testing.assert_allclose(F0, expect, rtol=1e-10)
    # Shortening lowers the force, lengthening raises it.
    assert np.all(np_(M.rigid_tendon_force(L, jnp.full(22, -0.1), a, p)) < F0)
    assert np.all(np_(M.rigid_tendon_force(L, jnp.full(22, 0.1), a, p)) > F0)
