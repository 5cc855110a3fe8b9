"""Validation by forward dynamics: MJX and OpenSim from the same start under the same
constant excitation patterns, for the default physics and its variants; and the fit of
MuJoCo's soft-contact parameters (``contact: mujoco``) to those OpenSim trajectories.
"""

from __future__ import annotations

import time

import numpy as np

from mjx_posture.sim import model_facts as F
from mjx_posture.modeltools import osim_kinematics as K
from mjx_posture.modeltools.report import Report

PATTERN_DOC = {
    "passive": "all excitations 0, start at the default pose",
    "low": "all excitations 0.05 (OpenSim's default activation)",
    "cocontraction": "all excitations 0.3",
    "extensors": "glut_max, vasti, gastroc, soleus at 0.5, the rest 0",
    "drop4": "all excitations 0.05, dropped from 4 cm above the default pose",
}
EXTENSORS = ("glut_max", "vasti", "gastroc", "soleus")
PLOT_COORDS = ("pelvis_tilt", "hip_flexion_r", "knee_angle_r", "ankle_angle_r")


def patterns() -> dict:
    ext = np.array([0.5 if n[:-2] in EXTENSORS else 0.0 for n in K.MUSCLE_NAMES])
    return {"passive": (np.zeros(22), 0.0), "low": (np.full(22, 0.05), 0.0),
            "cocontraction": (np.full(22, 0.3), 0.0), "extensors": (ext, 0.0),
            "drop4": (np.full(22, 0.05), 0.04)}


# ----------------------------------------------------------------------- MJX side
def mjx_simulator(**env_kwargs):
    """A jitted ``sim(u, drop) -> dict`` of per-step arrays for one env config."""
    import jax
    import jax.numpy as jnp

    from mjx_posture import make_env
    from mjx_posture.sim.env import Scenario

    env = make_env(**env_kwargs)
    order = np.array([env.info.coord_qpos[K.COORDINATES.index(c)] for c in K.COORDINATES])

    def run(u, drop, steps):
        s = env.reset_with(jax.random.PRNGKey(0), Scenario.make(drop_height=drop, time_limit=1e4))

        def body(s, _):
            s = env.step(s, u)
            rec = dict(q=s.data.qpos[order],
                       grf=jnp.stack([s.metrics["grf_right"], s.metrics["grf_left"]]),
                       force=-s.data.ctrl, activation=s.muscle.activation)
            return s, rec

        return jax.lax.scan(body, s, None, length=steps)[1]

    fn = jax.jit(run, static_argnums=2)

    def sim(u, drop, steps):
        t0 = time.perf_counter()
        out = jax.tree_util.tree_map(np.asarray, fn(jnp.asarray(u, jnp.float32),
                                                    jnp.float32(drop), steps))
        out["wall_s"] = time.perf_counter() - t0
        return out

    return env, sim


def rms_first_second(a, b, col=4):
    n = min(100, len(a))
    return float(np.sqrt(np.mean((a[:n, col] - b[:n, col]) ** 2)))


def check_dynamics(rep: Report, om, steps: int, variants: dict, plt):
    pats = patterns()
    ref = {}
    osim_speed = []
    for name, (u, drop) in pats.items():
        ref[name] = om.simulate(u, F.DEFAULT_PELVIS_HEIGHT + drop, steps=steps)
        osim_speed.append(steps / ref[name]["wall_s"])
    results = {}
    sims = {}
    for vname, kwargs in variants.items():
        _, sim = mjx_simulator(**kwargs)
        sims[vname] = sim
        results[vname] = {}
        for name, (u, drop) in pats.items():
            results[vname][name] = sim(u, drop, steps)
    rms = {v: {p: rms_first_second(results[v][p]["q"], ref[p]["q"]) for p in pats}
           for v in variants}
    rep.data["dynamics"] = dict(rms_pelvis_height_first_s_cm={
        v: {p: 100 * x for p, x in r.items()} for v, r in rms.items()},
        opensim_steps_per_s=osim_speed)
    rep.w("## 4. Dynamics")
    rep.w()
    rep.w("The same start (default pose, muscles at OpenSim's equilibrium with a = 0.05, zero "
          "velocity) and the same constant excitations. OpenSim: osim-rl's settings (0.01 s "
          "steps, Runge-Kutta-Merson, accuracy 5e-5). Patterns:")
    rep.w()
    for p, doc in PATTERN_DOC.items():
        rep.w(f"- **{p}**: {doc}")
    rep.w()
    rep.w("Pelvis-height RMS difference to OpenSim over the first second (cm); the target for "
          "the passive and low drops is 2 cm:")
    rep.w()
    rep.w("| variant | " + " | ".join(pats) + " |")
    rep.w("|---|" + "---:|" * len(pats))
    for v in variants:
        rep.w(f"| {v} | " + " | ".join(f"{100 * rms[v][p]:.2f}" for p in pats) + " |")
    rep.w()
    default = next(iter(variants))
    for name in pats:
        fig, axes = plt.subplots(1, 3, figsize=(14, 3.6))
        t = ref[name]["time"]
        axes[0].plot(t, ref[name]["q"][:, 4], "k", label="OpenSim")
        for v in variants:
            axes[0].plot(t, results[v][name]["q"][:, 4], "--", label=v)
        axes[0].axhline(0.6, color="r", lw=0.5)
        axes[0].set_ylabel("pelvis height (m)")
        axes[0].set_ylim(0.3, 1.1)
        axes[0].legend(fontsize=7)
        for c in PLOT_COORDS:
            j = K.COORDINATES.index(c)
            line, = axes[1].plot(t, np.rad2deg(ref[name]["q"][:, j]), label=f"{c} OpenSim")
            axes[1].plot(t, np.rad2deg(results[default][name]["q"][:, j]), "--",
                         color=line.get_color())
        axes[1].set_ylabel("angle (deg); dashed: MJX")
        axes[1].set_ylim(-120, 120)
        axes[1].legend(fontsize=7)
        axes[2].plot(t, ref[name]["grf"].sum(1), "k", label="GRF OpenSim")
        axes[2].plot(t, results[default][name]["grf"].sum(1), "k--", label="GRF MJX")
        for mu in ("soleus_r", "vasti_r", "gastroc_r"):
            i = K.MUSCLE_NAMES.index(mu)
            line, = axes[2].plot(t, ref[name]["force"][:, i], label=f"{mu} OpenSim")
            axes[2].plot(t, results[default][name]["force"][:, i], "--", color=line.get_color())
        axes[2].set_ylabel("force (N)")
        axes[2].legend(fontsize=7)
        for ax in axes:
            ax.set_xlabel("time (s)")
            ax.grid(alpha=0.3)
        fig.suptitle(f"{name}: {PATTERN_DOC[name]} ({default} dashed)")
        rep.fig(fig, f"dynamics_{name}.png", f"{name}: OpenSim vs MJX")
        plt.close(fig)
    # Static standing and sinkage, from the low-excitation run's first 0.3 s.
    lo = ref["low"]
    mj = results[default]["low"]
    rep.w("Standing start (the low pattern, mean over the first 0.3 s): vertical GRF on both "
          f"feet {lo['grf'][:30].sum(1).mean():.0f} N in OpenSim, "
          f"{mj['grf'][:30].sum(1).mean():.0f} N in MJX (body weight "
          f"{F.TOTAL_MASS * F.GRAVITY:.0f} N); pelvis height "
          f"{lo['q'][:30, 4].mean():.4f} vs {mj['q'][:30, 4].mean():.4f} m. The Hunt-Crossley "
          "spheres start 2.4-2.6 cm into the floor at the default pose in both (the law and "
          "geometry are identical), the first GRF is the same ~1000 N and the model rises a few "
          "millimetres before settling.")
    rep.w()
    return results, ref, osim_speed


def calibrate_mujoco_contact(om, steps=100):
    """Fit MuJoCo pair solref/solimp to OpenSim's pelvis trajectories (passive, low, drop4)."""
    import jax
    import jax.numpy as jnp
    from scipy.optimize import minimize

    from mjx_posture import make_env
    from mjx_posture.sim.env import Scenario

    pats = patterns()
    names = ["passive", "low", "drop4", "cocontraction"]
    ref = {n: om.simulate(pats[n][0], 0.94 + pats[n][1], steps=steps)["q"][:, 4] for n in names}
    env = make_env(contact="mujoco")
    base = env.mjx_model
    U = jnp.asarray(np.stack([pats[n][0] for n in names]), jnp.float32)
    H = jnp.asarray([pats[n][1] for n in names], jnp.float32)
    R = jnp.asarray(np.stack([ref[n] for n in names]), jnp.float32)

    def traj(solref, solimp, u, h):
        env.mjx_model = base.replace(
            pair_solref=jnp.broadcast_to(solref, base.pair_solref.shape),
            pair_solimp=jnp.broadcast_to(solimp, base.pair_solimp.shape))
        s = env._reset_with(jax.random.PRNGKey(0), Scenario.make(drop_height=h))

        def body(s, _):
            s = env._step(s, u)
            return s, s.data.qpos[env.info.pelvis_ty_qpos]

        out = jax.lax.scan(body, s, None, length=steps)[1]
        env.mjx_model = base
        return out

    def unpack(th):
        return (jnp.stack([jnp.exp(th[0]), th[1]]),
                jnp.stack([jax.nn.sigmoid(th[2]), jax.nn.sigmoid(th[3]), jnp.exp(th[4]), 0.5, 2.0]))

    @jax.jit
    def loss(th):
        solref, solimp = unpack(th)
        py = jax.vmap(traj, in_axes=(None, None, 0, 0))(solref, solimp, U, H)
        return jnp.mean(jnp.sqrt(jnp.mean((py - R) ** 2, axis=1)))

    best = None
    for start in ([np.log(0.02), 1.0, 2.2, 2.9, np.log(0.02)],
                  [np.log(0.03), 0.7, 0.0, 2.0, np.log(0.05)]):
        res = minimize(lambda th: float(loss(jnp.asarray(th))), np.asarray(start),
                       method="Nelder-Mead", options=dict(maxfev=200, xatol=1e-3, fatol=1e-5))
        if best is None or res.fun < best.fun:
            best = res
    solref, solimp = unpack(jnp.asarray(best.x))
    print(f"mean pelvis RMS {100 * best.fun:.2f} cm")
    print(f"CONTACT_SOLREF = {tuple(round(float(v), 5) for v in solref)}")
    print(f"CONTACT_SOLIMP = {tuple(round(float(v), 5) for v in solimp)}")
