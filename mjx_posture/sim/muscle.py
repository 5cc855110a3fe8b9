"""Thelen-2003 muscle (OpenSim ``Thelen2003Muscle``, 4.x) in pure JAX.

Everything here is elementwise over the 22 muscles (or any leading batch shape):

* activation dynamics as OpenSim 4.0-4.6 integrates them: ``da/dt = (u - a) / tau`` with
  ``tau = tau_a (0.5 + 1.5 a)`` when ``u > a`` and ``tau_d / (0.5 + 1.5 a)`` otherwise;
  the force uses ``max(a, 0.01)``;
* active force-length ``exp(-(l - 1)^2 / 0.45)``; passive force-length with per-muscle
  ``KshapePassive`` / ``FmaxMuscleStrain``; tendon force-strain with OpenSim's exact toe
  constants; force-velocity (Af 0.25, Flen 1.4, vmax 15 l_opt/s, the velocity scaled by
  ``0.25 + 0.75 a`` as in Thelen 2003) with OpenSim's linear extrapolation beyond the
  concentric asymptote and 95 % of the eccentric one;
* fixed-width (constant-thickness) pennation.

Two tendon models share these curves:

* ``elastic`` (OpenSim's model): fibre length is a state; its velocity comes from
  inverting force-velocity so that fibre and tendon forces balance. That ODE is stiff
  at low activation (time constants of a millisecond), so it is integrated with implicit
  Euler (safeguarded Newton, unrolled, elementwise) — stable at any step size.
* ``rigid``: tendon length is its slack length; fibre length and velocity follow from
  the MTU length and lengthening speed. Cheaper and state-free, but wrong for the
  gastrocnemius and soleus, whose slack lengths are 5-9 x their fibre length.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_posture.sim import model_facts as F
from mjx_posture.sim.model_facts import MUSCLE_NAMES

C = F.THELEN_COMMON
_E3 = math.exp(3.0)
_K_TOE = 3.0
_F_TOE = 0.33


@struct.dataclass
class MuscleParams:
    """Per-muscle constants, arrays of shape (22,) in OpenSim muscle order."""

    fmax: jax.Array
    l_opt: jax.Array
    l_slack: jax.Array
    height: jax.Array  # l_opt * sin(pennation at l_opt): fixed-width parallelogram
    l_min: jax.Array  # shortest fibre: pennation limit acos(0.1), or 1 % of l_opt
    e0_tendon: jax.Array
    e0_muscle: jax.Array
    k_pe: jax.Array
    vmax: float = struct.field(pytree_node=False, default=C["vmax"])
    tau_act: float = struct.field(pytree_node=False, default=C["tau_act"])
    tau_deact: float = struct.field(pytree_node=False, default=C["tau_deact"])
    k_active: float = struct.field(pytree_node=False, default=C["KshapeActive"])
    af: float = struct.field(pytree_node=False, default=C["Af"])
    flen: float = struct.field(pytree_node=False, default=C["Flen"])
    fv_extrap: float = struct.field(pytree_node=False, default=C["fv_extrap"])
    a_min: float = struct.field(pytree_node=False, default=C["min_activation"])


def default_params(dtype=jnp.float32) -> MuscleParams:
    """Parameters of the 22 gait14dof22musc muscles."""
    rows = [F.MUSCLES[m[:-2]] for m in MUSCLE_NAMES]
    fmax, l_opt, l_slack, alpha, e0t, e0m, kpe = (np.array(c, float) for c in zip(*rows))
    height = l_opt * np.sin(alpha)
    l_min = np.maximum(height / math.sin(C["max_pennation"]), 0.01 * l_opt)
    arr = lambda x: jnp.asarray(x, dtype)  # noqa: E731
    return MuscleParams(arr(fmax), arr(l_opt), arr(l_slack), arr(height), arr(l_min),
                        arr(e0t), arr(e0m), arr(kpe))


# ----------------------------------------------------------------------- activation
def activation_step(u, a, dt, p: MuscleParams):
    """Advance activation by ``dt`` (excitation ``u`` held constant).

    Exponential integrator with the time constant taken at the step's midpoint
    (predictor-corrector): second-order accurate, and like the exact solution it
    approaches ``u`` monotonically and never overshoots it, whatever ``dt``
    (``tests/test_muscle.py`` checks it against the closed-form step response).
    """
    u = jnp.clip(u, 0.0, 1.0)
    rising = u > a  # the branch is fixed over a step, as the sign of u - a cannot change
    tau0 = jnp.where(rising, p.tau_act * (0.5 + 1.5 * a), p.tau_deact / (0.5 + 1.5 * a))
    a_half = u + (a - u) * jnp.exp(-0.5 * dt / tau0)
    tau = jnp.where(rising, p.tau_act * (0.5 + 1.5 * a_half), p.tau_deact / (0.5 + 1.5 * a_half))
    return u + (a - u) * jnp.exp(-dt / tau)


def force_activation(a, p: MuscleParams):
    """The activation that generates force: clamped to [a_min, 1]."""
    return jnp.clip(a, p.a_min, 1.0)


# ---------------------------------------------------------------------------- curves
def fal(l_norm, p: MuscleParams):
    """Active force-length multiplier."""
    return jnp.exp(-((l_norm - 1.0) ** 2) / p.k_active)


def fpe(l_norm, p: MuscleParams):
    """Passive force-length multiplier (zero below optimal length)."""
    x = jnp.maximum(l_norm - 1.0, 0.0)
    return (jnp.exp(p.k_pe * x / p.e0_muscle) - 1.0) / (jnp.exp(p.k_pe) - 1.0)


def _toe(p: MuscleParams):
    e_toe = 99.0 * p.e0_tendon * _E3 / (166.0 * _E3 - 67.0)
    k_lin = 0.67 / (p.e0_tendon - e_toe)
    return e_toe, k_lin


def fse(strain, p: MuscleParams):
    """Tendon force-strain multiplier (OpenSim's exact toe/linear constants)."""
    e_toe, k_lin = _toe(p)
    toe = _F_TOE / (_E3 - 1.0) * (jnp.exp(_K_TOE * jnp.clip(strain, 0.0, e_toe) / e_toe) - 1.0)
    return jnp.where(strain > e_toe, k_lin * (strain - e_toe) + _F_TOE, toe)


def _fv_b(fm, afl, p: MuscleParams):
    """Thelen's ``b`` and ``db/dFm`` (concentric for fm <= afl, else eccentric)."""
    c_ecc = (2.0 + 2.0 / p.af) / (p.flen - 1.0)
    conc = fm <= afl
    b = jnp.where(conc, afl + fm / p.af, c_ecc * (afl * p.flen - fm))
    db = jnp.where(conc, 1.0 / p.af, -c_ecc)
    return b, db


def dlce_norm(a, fal_, afalfv, p: MuscleParams):
    """Normalised fibre velocity (l_opt/s per vmax) from ``a fal fv``.

    OpenSim's ``calcdlceN``: Thelen 2003 eqs. 6-7 inside (0, 0.95 Flen a fal), linear
    extrapolation (with the slope at the boundary) outside.
    """
    afl = a * fal_
    scale = 0.25 + 0.75 * a
    hi = p.fv_extrap * p.flen * afl
    inside = (afalfv > 0.0) & (afalfv < hi)
    fm0 = jnp.where(afalfv <= 0.0, 0.0, hi)
    fm_eval = jnp.where(inside, afalfv, fm0)
    b, db = _fv_b(fm_eval, afl, p)
    v_eval = scale * (fm_eval - afl) / b
    slope = scale / b - scale * (fm_eval - afl) / (b * b) * db
    return jnp.where(inside, v_eval, v_eval + slope * (afalfv - fm0))


def fv(v_norm, a, p: MuscleParams):
    """Force-velocity multiplier: the inverse of :func:`dlce_norm` (extrapolation too).

    ``v_norm`` is fibre velocity / (vmax l_opt), lengthening positive. In ratio units
    r = fm / (a fal) and w = v_norm / (0.25 + 0.75 a) the Thelen curve is
    w = (r - 1) / (1 + r / Af) (shortening) and w = (r - 1) / (c (Flen - r)) (lengthening),
    c = (2 + 2 / Af) / (Flen - 1); OpenSim continues it linearly below r = 0 and above
    r = 0.95 Flen.
    """
    w = v_norm / (0.25 + 0.75 * a)
    c = (2.0 + 2.0 / p.af) / (p.flen - 1.0)
    r_hi = p.fv_extrap * p.flen
    w_hi = (r_hi - 1.0) / (c * (p.flen - r_hi))
    wc = jnp.clip(w, -1.0, w_hi)
    ratio = jnp.where(wc <= 0.0, (1.0 + wc) / (1.0 - wc / p.af),
                      (1.0 + c * wc * p.flen) / (1.0 + c * wc))
    slope_lo = 1.0 + 1.0 / p.af  # dw/dr at r = 0
    slope_hi = (p.flen - 1.0) / (c * (p.flen - r_hi) ** 2)  # dw/dr at r = r_hi
    ratio = jnp.where(w < -1.0, (w + 1.0) / slope_lo, ratio)
    return jnp.where(w > w_hi, r_hi + (w - w_hi) / slope_hi, ratio)


# ------------------------------------------------------------------------- pennation
def cos_pennation(l_fibre, p: MuscleParams):
    l = jnp.maximum(l_fibre, p.l_min)
    return jnp.sqrt(jnp.maximum(1.0 - (p.height / l) ** 2, 1e-4))


def fibre_from_mtu_rigid(mtu_length, p: MuscleParams):
    """Rigid tendon: fibre length from MTU length (tendon at slack length)."""
    along = jnp.maximum(mtu_length - p.l_slack, 0.0)
    return jnp.maximum(jnp.sqrt(along ** 2 + p.height ** 2), p.l_min)


# ------------------------------------------------------------------- rigid tendon
def rigid_tendon_force(mtu_length, mtu_speed, a, p: MuscleParams):
    """Tendon force (N, tension positive) of the rigid-tendon muscle."""
    a = force_activation(a, p)
    l = fibre_from_mtu_rigid(mtu_length, p)
    cos_a = cos_pennation(l, p)
    ln = l / p.l_opt
    fa = fal(ln, p)
    v_norm = mtu_speed * cos_a / (p.vmax * p.l_opt)
    f_fibre = a * fa * fv(v_norm, a, p) + fpe(ln, p)
    return p.fmax * f_fibre * cos_a


# ----------------------------------------------------------------- elastic tendon
def elastic_tendon_force(mtu_length, l_fibre, p: MuscleParams):
    """Tendon force (N) of the elastic-tendon muscle: a function of lengths only."""
    cos_a = cos_pennation(l_fibre, p)
    strain = (mtu_length - l_fibre * cos_a) / p.l_slack - 1.0
    return p.fmax * fse(strain, p)


def fibre_velocity(mtu_length, l_fibre, a, p: MuscleParams):
    """Fibre lengthening velocity (m/s) that balances fibre and tendon force."""
    a = force_activation(a, p)
    l = jnp.maximum(l_fibre, p.l_min)
    cos_a = cos_pennation(l, p)
    ln = l / p.l_opt
    f_t = fse((mtu_length - l * cos_a) / p.l_slack - 1.0, p)
    afalfv = f_t / cos_a - fpe(ln, p)
    return dlce_norm(a, fal(ln, p), afalfv, p) * p.vmax * p.l_opt


def _fibre_resid(l, mtu_length, l_fibre, a, dt, p: MuscleParams):
    """Implicit Euler's residual of the fibre: zero at the step's new length ``l``."""
    return l - l_fibre - dt * fibre_velocity(mtu_length, l, a, p)


def _fibre_solve(mtu_length, l_fibre, a, dt, p: MuscleParams, iters: int):
    l0 = l_fibre
    lo = p.l_min
    hi = jnp.maximum(mtu_length, p.l_min * 1.001)

    def resid(l):
        return _fibre_resid(l, mtu_length, l0, a, dt, p)

    l = jnp.clip(l0, lo, hi)
    for _ in range(iters):
        r, dr = jax.jvp(resid, (l,), (jnp.ones_like(l),))
        lo = jnp.where(r < 0.0, l, lo)
        hi = jnp.where(r > 0.0, l, hi)
        newton = l - r / jnp.where(jnp.abs(dr) > 1e-9, dr, 1e-9)
        # Closed bracket: a converged iterate sits on a bracket end and must stay put.
        ok = (newton >= lo) & (newton <= hi) & (dr > 0.0)
        l = jnp.where(ok, newton, 0.5 * (lo + hi))
    return l


@functools.partial(jax.custom_jvp, nondiff_argnums=(5,))
def fibre_step(mtu_length, l_fibre, a, dt, p: MuscleParams, iters: int = 4):
    """Implicit-Euler update of fibre length over ``dt`` (elementwise).

    Solves ``l = l0 + dt * v(l)`` by Newton's method inside a bracket that shrinks every
    iteration (bisection if a Newton step leaves it), unrolled for ``iters`` steps so
    XLA fuses it into one elementwise kernel.

    Derivatives (forward and reverse mode) are the implicit function theorem's at the
    returned length, ``dl = -(dr/dl)^-1 (dr/dx) dx`` for the residual ``r``: the slope of
    the implicit Euler step itself. Differentiating the unrolled iterations instead gives
    the slope of the bracket's bookkeeping wherever a bisection step was taken, e.g. 1.12
    against the true 0.43 for a hip muscle of the standing body, which compounds into
    gradients of 1e16 over half a second of control (``mjx_posture.learn.apg``).
    """
    return _fibre_solve(mtu_length, l_fibre, a, dt, p, iters)


@fibre_step.defjvp
def _fibre_step_jvp(iters, primals, tangents):
    mtu_length, l_fibre, a, dt, p = primals
    l = _fibre_solve(mtu_length, l_fibre, a, dt, p, iters)
    dr_dl = jax.jvp(lambda x: _fibre_resid(x, mtu_length, l_fibre, a, dt, p), (l,),
                    (jnp.ones_like(l),))[1]
    dr_dx = jax.jvp(lambda *x: _fibre_resid(l, *x), primals, tangents)[1]
    # dr/dl = 1 - dt v'(l) > 0 wherever the step has a unique root; the guard only keeps a
    # degenerate root (the bracket's end at l_min) from dividing by zero.
    safe = jnp.where(jnp.abs(dr_dl) > 1e-9, dr_dl, 1e-9)
    return l, -dr_dx / safe


def equilibrium_fibre_length(mtu_length, a, p: MuscleParams, iters: int = 60):
    """Static fibre length where fibre and tendon forces balance (zero velocity).

    Bisection on ``(a fal + fpe) cos(alpha) - fse``, which decreases monotonically
    enough over [l_min, L] for this model; used at reset, like OpenSim's
    ``equilibrateMuscles``.
    """
    a = force_activation(a, p)

    def g(l):
        cos_a = cos_pennation(l, p)
        ln = l / p.l_opt
        fibre = (a * fal(ln, p) + fpe(ln, p)) * cos_a
        tendon = fse((mtu_length - l * cos_a) / p.l_slack - 1.0, p)
        return fibre - tendon

    lo = jnp.broadcast_to(p.l_min, jnp.shape(mtu_length))
    hi = jnp.maximum(mtu_length, p.l_min * 1.001)

    def body(_, bounds):
        lo, hi = bounds
        mid = 0.5 * (lo + hi)
        pos = g(mid) > 0.0  # fibre stronger than tendon: fibre must be shorter
        return jnp.where(pos, lo, mid), jnp.where(pos, mid, hi)

    lo, hi = jax.lax.fori_loop(0, iters, body, (lo, hi))
    return 0.5 * (lo + hi)
