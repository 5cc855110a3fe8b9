"""Validate the MJX model against the real OpenSim and write ``docs/model_validation.md``.

    python -m mjx_posture.validate [--osim PATH] [--out docs/model_validation.md]

Needs the ``validate`` extra (``pip install -e '.[validate]'``: PyPI ``opensim`` and
matplotlib). Without ``--osim`` the published model file is taken from the osim-rl
source distribution on PyPI (cached under ``--cache``). Compares, on the same model:

1. mass and centre of mass;
2. MTU lengths and moment arms of all 22 muscles over random poses;
3. the Thelen muscle itself (equilibrium fibre lengths, fibre velocities at random
   states);
4. forward dynamics from the same start under constant excitation patterns (passive,
   low, co-contraction, extensors, a 4 cm drop): pelvis height, joint angles, ground
   reaction forces, muscle forces; for the default physics and for variants (physics
   substeps, rigid tendons, MuJoCo's own contacts);
5. simulation speed of both.

``--calibrate-mujoco-contact`` instead fits MuJoCo's soft-contact parameters (used by
``contact: mujoco``) to OpenSim's drop trajectories and prints them.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from mjx_posture.modeltools import fit as B
from mjx_posture import model_facts as F
from mjx_posture.modeltools import osim_kinematics as K

PATTERN_DOC = {
    "passive": "all excitations 0, start at the default pose",
    "low": "all excitations 0.05 (OpenSim's default activation)",
    "cocontraction": "all excitations 0.3",
    "extensors": "glut_max, vasti, gastroc, soleus at 0.5, the rest 0",
    "drop4": "all excitations 0.05, dropped from 4 cm above the default pose",
}
EXTENSORS = ("glut_max", "vasti", "gastroc", "soleus")
LEG = ("hip_flexion", "hip_adduction", "knee_angle", "ankle_angle")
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
    from mjx_posture.env import Scenario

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


# -------------------------------------------------------------------------- report
class Report:
    def __init__(self, out: Path):
        self.out = out
        self.fig_dir = out.parent / "figures"
        self.fig_dir.mkdir(parents=True, exist_ok=True)
        self.lines: list[str] = []
        self.data: dict = {}

    def w(self, s=""):
        self.lines.append(s)

    def fig(self, fig, name, caption):
        path = self.fig_dir / name
        fig.savefig(path, dpi=110, bbox_inches="tight")
        self.w(f"![{caption}](figures/{name})")
        self.w()

    def save(self):
        self.out.write_text("\n".join(self.lines) + "\n")
        (self.out.parent / "model_validation.json").write_text(json.dumps(self.data, indent=1))


def check_mass(rep: Report, om, mj):
    mass, com = om.mass_and_com()
    import mujoco

    m = mj
    d = mujoco.MjData(m)
    d.qpos[:] = m.qpos0
    mujoco.mj_forward(m, d)
    c = d.subtree_com[0]
    com_mj_os = np.array([c[0], c[2], -c[1]])
    rep.data["mass"] = dict(opensim=mass, mjx=float(m.body_mass.sum()),
                            com_opensim=com.tolist(), com_mjx=com_mj_os.tolist())
    rep.w("## 1. Mass and centre of mass")
    rep.w()
    rep.w("| | OpenSim | MJCF |")
    rep.w("|---|---:|---:|")
    rep.w(f"| total mass (kg) | {mass:.4f} | {m.body_mass.sum():.4f} |")
    rep.w(f"| COM at the default pose (m, OpenSim frame) | {np.round(com, 4).tolist()} | "
          f"{np.round(com_mj_os, 4).tolist()} |")
    rep.w()


def check_kinematics(rep: Report, om, mj, n_poses: int, plt):
    import mujoco

    m = mj
    d = mujoco.MjData(m)
    names = [m.joint(i).name for i in range(m.njnt)]
    coords = [f"{c}_{s}" for s in ("r", "l") for c in LEG]

    def mj_len(q):
        for i, n in enumerate(names):
            d.qpos[m.jnt_qposadr[i]] = q.get(n, 0.0)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_tendon(m, d)
        return d.ten_length.copy()

    def mj_arms(q, h=1e-6):
        return np.stack([-(mj_len(q | {c: q[c] + h}) - mj_len(q | {c: q[c] - h})) / (2 * h)
                         for c in coords], 1)

    rng = np.random.default_rng(2024)
    rows = {mu: dict(L=[], r=[]) for mu in K.MUSCLE_NAMES}
    standing = {mu: [] for mu in K.MUSCLE_NAMES}
    for k in range(n_poses):
        ranges = B.FIT_RANGES if k % 2 == 0 else B.STANDING_RANGES
        q = dict(K.DEFAULT_POSE)
        for c in LEG:
            for s in ("r", "l"):
                q[f"{c}_{s}"] = rng.uniform(*ranges[c])
        om.set_pose(q)
        L_os = om.mtu_lengths()
        r_os = om.moment_arms(coords)
        L_mj = mj_len(q)
        r_mj = mj_arms(q)
        for i, mu in enumerate(K.MUSCLE_NAMES):
            spans = [j for j, c in enumerate(coords) if c[:-2] in B.spanned(mu[:-2])
                     and c.endswith(mu[-1])]
            rows[mu]["L"].append(abs(L_mj[i] - L_os[i]))
            err = np.abs(r_mj[i, spans] - r_os[i, spans])
            rows[mu]["r"].extend(err.tolist())
            if k % 2 == 1:
                standing[mu].extend(err.tolist())
    all_r = np.concatenate([rows[mu]["r"] for mu in K.MUSCLE_NAMES])
    all_st = np.concatenate([standing[mu] for mu in K.MUSCLE_NAMES])
    all_L = np.concatenate([rows[mu]["L"] for mu in K.MUSCLE_NAMES])
    rep.data["kinematics"] = dict(
        poses=n_poses, arm_mean_mm=1e3 * all_r.mean(), arm_max_mm=1e3 * all_r.max(),
        arm_standing_mean_mm=1e3 * all_st.mean(), length_mean_mm=1e3 * all_L.mean(),
        length_max_mm=1e3 * all_L.max(),
        per_muscle={mu: dict(L_mean_mm=1e3 * np.mean(v["L"]), L_max_mm=1e3 * np.max(v["L"]),
                             arm_mean_mm=1e3 * np.mean(v["r"]), arm_max_mm=1e3 * np.max(v["r"]))
                    for mu, v in rows.items()})
    kin = rep.data["kinematics"]
    rep.w("## 2. Muscle paths: MTU lengths and moment arms")
    rep.w()
    rep.w(f"{n_poses} random poses of both legs: half uniform over the ranges the "
          "CoordinateLimitForces allow (hip flexion -30..120 deg, adduction -40..30, knee "
          "-140..0, ankle -40..20), half near standing (hip -17..34 deg, adduction +-11, "
          "knee -46..0, ankle -23..17). OpenSim: `Muscle.getLength`, "
          "`computeMomentArm`; MJCF: MuJoCo tendon lengths, moment arms by central "
          "differences. Errors are over every (muscle, coordinate it crosses) pair.")
    rep.w()
    rep.w(f"**Moment arms: mean error {kin['arm_mean_mm']:.2f} mm over all poses "
          f"({kin['arm_standing_mean_mm']:.2f} mm near standing), max "
          f"{kin['arm_max_mm']:.1f} mm. MTU length: mean {kin['length_mean_mm']:.2f} mm, max "
          f"{kin['length_max_mm']:.1f} mm.** (MyoConverter's gait10dof18musc: 9.8 mm mean.)")
    rep.w()
    rep.w("| muscle (right) | MTU length mean / max (mm) | moment arm mean / max (mm) | path in the MJCF |")
    rep.w("|---|---:|---:|---|")
    for mu in K.MUSCLE_NAMES[:11]:
        v = kin["per_muscle"][mu]
        labels = sorted({lab for _, _, lab in B.muscle_sites(mu) if lab != "published"})
        how = "; ".join(labels) if labels else "published points only"
        rep.w(f"| {mu} | {v['L_mean_mm']:.2f} / {v['L_max_mm']:.2f} | "
              f"{v['arm_mean_mm']:.2f} / {v['arm_max_mm']:.2f} | {how} |")
    rep.w()
    # Curves: knee moment arms against knee angle, hip ones against hip flexion.
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, coord, mus in ((axes[0], "knee_angle_r", ("hamstrings_r", "bifemsh_r", "rect_fem_r",
                                                       "vasti_r", "gastroc_r")),
                           (axes[1], "hip_flexion_r", ("hamstrings_r", "glut_max_r",
                                                       "iliopsoas_r", "rect_fem_r"))):
        lo, hi = np.deg2rad(F.LIMITS[coord[:-2]])
        grid = np.linspace(lo, hi, 60)
        os_vals, mj_vals = [], []
        for g in grid:
            q = dict(K.DEFAULT_POSE) | {coord: g}
            om.set_pose(q)
            os_vals.append(om.moment_arms([coord])[:, 0])
            mj_vals.append(mj_arms(q)[:, coords.index(coord)])
        os_vals, mj_vals = np.array(os_vals), np.array(mj_vals)
        for mu in mus:
            i = K.MUSCLE_NAMES.index(mu)
            line, = ax.plot(np.rad2deg(grid), 100 * os_vals[:, i], label=f"{mu} OpenSim")
            ax.plot(np.rad2deg(grid), 100 * mj_vals[:, i], "--", color=line.get_color(),
                    label=f"{mu} MJCF")
        ax.set_xlabel(f"{coord} (deg)")
        ax.set_ylabel("moment arm (cm)")
        ax.legend(fontsize=7, ncol=2)
        ax.grid(alpha=0.3)
    rep.fig(fig, "moment_arms.png", "Moment arms against joint angle, OpenSim (solid) vs MJCF (dashed)")
    plt.close(fig)


def check_muscle(rep: Report, om):
    """Equilibrium fibre lengths and fibre velocities at random states vs OpenSim."""
    import jax
    import jax.numpy as jnp

    from mjx_posture import muscle as mus

    osim = om.osim
    model = osim.Model(om.path)
    s = model.initSystem()
    model.equilibrateMuscles(s)
    model.realizeDynamics(s)
    ms = model.getMuscles()
    L = np.array([ms.get(i).getLength(s) for i in range(22)])
    lf_os = np.array([ms.get(i).getFiberLength(s) for i in range(22)])
    ft_os = np.array([ms.get(i).getTendonForce(s) for i in range(22)])
    with jax.enable_x64(True):
        p = mus.default_params(jnp.float64)
        lf = np.asarray(mus.equilibrium_fibre_length(jnp.asarray(L), 0.05, p))
        ft = np.asarray(mus.elastic_tendon_force(jnp.asarray(L), jnp.asarray(lf), p))
        rng = np.random.default_rng(0)
        v_err, f_err, v_max = [], [], 0.0
        for _ in range(20):
            a = rng.uniform(0.0, 1.0, 22)
            scale = rng.uniform(0.85, 1.15, 22)
            for i in range(22):
                mu = osim.Thelen2003Muscle.safeDownCast(ms.get(i))
                mu.setActivation(s, float(a[i]))
                mu.setFiberLength(s, float(lf_os[i] * scale[i]))
            model.realizeDynamics(s)
            v_os = np.array([ms.get(i).getFiberVelocity(s) for i in range(22)])
            F_os = np.array([ms.get(i).getTendonForce(s) for i in range(22)])
            v = np.asarray(mus.fibre_velocity(jnp.asarray(L), jnp.asarray(lf_os * scale),
                                              jnp.asarray(a), p))
            Fm = np.asarray(mus.elastic_tendon_force(jnp.asarray(L), jnp.asarray(lf_os * scale), p))
            v_err.append(np.abs(v - v_os) / (np.abs(v_os) + 1e-3))
            f_err.append(np.abs(Fm - F_os))
            v_max = max(v_max, float(np.abs(v_os).max()))
    rep.data["muscle"] = dict(eq_fibre_max_err_m=float(np.abs(lf - lf_os).max()),
                              eq_force_max_err_N=float(np.abs(ft - ft_os).max()),
                              fibre_velocity_max_rel_err=float(np.max(v_err)),
                              tendon_force_max_err_N=float(np.max(f_err)),
                              largest_fibre_velocity=v_max)
    d = rep.data["muscle"]
    rep.w("## 3. The muscle model")
    rep.w()
    rep.w("`mjx_posture.muscle` (float64 here) against OpenSim's `Thelen2003Muscle` on the same "
          "model: equilibrium at the default pose with a = 0.05 (OpenSim "
          "`equilibrateMuscles`), and 20 random non-equilibrium states (activation U(0, 1), "
          "fibre length 0.85-1.15 x equilibrium) where OpenSim's fibre velocity comes from "
          "inverting force-velocity, linear extrapolation included.")
    rep.w()
    rep.w("| quantity | max difference |")
    rep.w("|---|---:|")
    rep.w(f"| equilibrium fibre length | {d['eq_fibre_max_err_m']:.1e} m |")
    rep.w(f"| equilibrium tendon force | {d['eq_force_max_err_N']:.1e} N |")
    rep.w(f"| tendon force at random states | {d['tendon_force_max_err_N']:.1e} N |")
    rep.w(f"| fibre velocity at random states (relative) | {d['fibre_velocity_max_rel_err']:.1e} "
          f"(velocities up to {d['largest_fibre_velocity']:.0f} m/s) |")
    rep.w()
    rep.w("Those velocities are why the fibre ODE is integrated implicitly: at low activation "
          "its time constant is ~1 ms.")
    rep.w()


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


def write_header(rep: Report, osim_path):
    import mujoco

    rep.w("# Model validation: MJX gait14dof22musc against OpenSim")
    rep.w()
    rep.w(f"Generated by `python -m mjx_posture.validate` on {time.strftime('%Y-%m-%d')} "
          f"(OpenSim {__import__('opensim').__version__}, MuJoCo {mujoco.__version__}), "
          f"model file `{Path(osim_path).name}` from osim-rl {__import__('mjx_posture.modeltools.opensim_ref', fromlist=['x']).OSIM_RL_VERSION}. "
          "Figures in `docs/figures/`, numbers in `docs/model_validation.json`.")
    rep.w()


def write_differences(rep: Report, speeds):
    rep.w("## 5. Where and why the models differ")
    rep.w()
    rep.w("- **Knee.** OpenSim translates the tibia along SimmSplines of the knee angle; the MJCF "
          "uses one hinge about a fixed femur point fitted to that motion (tibia origin error "
          "0 at extension, <= 1.5 mm for knee angles above -70 deg, 5.5 mm at the deepest "
          "flexion). This is most of the error in bifemsh, whose path points are all published.")
    rep.w("- **Conditional and moving path points.** MuJoCo spatial tendons have neither. Each "
          "such point became a fixed site fitted to OpenSim's lengths and moment arms (standing "
          "weighted), see the table in section 2. The largest residuals are iliopsoas above "
          "80 deg of hip flexion and gastroc beyond 80 deg of knee flexion, where OpenSim drops "
          "a point (there OpenSim's gastroc even turns into a knee extensor, a known quirk of "
          "this model family, opensim-models issue #129; the MJCF keeps it a flexor).")
    rep.w("- **Contact.** The default `contact: hunt_crossley` is OpenSim's own law on the same "
          "spheres (section 4). Its stiffness, dissipation and regularised friction enter the "
          "linearly implicit step (see Integrator), so it is stable at 1 ms (10 substeps, the "
          "default) and at 2 ms, though 2 ms drifts more under strong excitation (table "
          "above). `contact: mujoco` uses MuJoCo's soft contacts with parameters fitted "
          "to these trajectories: faster per step on a CPU peer, but its foot rocks differently "
          "(worse on the passive drop).")
    rep.w("- **Tendon.** The default elastic tendon is OpenSim's model. `tendon: rigid` (row "
          "above) shows what rigidity costs: the gastrocnemius and soleus tendons are 5-9 x "
          "their fibres and strain 10 % at Fmax, so the ankle behaves differently.")
    rep.w("- **Integrator.** OpenSim integrates with an error-controlled Runge-Kutta-Merson; MJX "
          "steps linearly implicit Euler on the skeleton, (M + dt C + dt^2 K) dv = dt f with the "
          "stiffness K and damping C of the contact law, the joint-limit forces and the rigid "
          "tendon's force-velocity curve (explicit Euler rang at the step period and blew up "
          "under a loaded heel on an incline and with rigid tendons), semi-implicit positions, "
          "implicit fibre lengths and a second-order activation update. Standing is an unstable equilibrium, so trajectory differences "
          "grow once the body starts to fall; the comparison window is the first second.")
    rep.w()
    rep.w("## 6. Speed on this machine")
    rep.w()
    rep.w(f"OpenSim forward simulation: {np.mean(speeds):.0f} steps of 0.01 s per second "
          f"(range {np.min(speeds):.0f}-{np.max(speeds):.0f} over the patterns, one core). "
          "See BENCHMARKS.md for MJX and native MuJoCo.")
    rep.w()


def calibrate_mujoco_contact(om, steps=100):
    """Fit MuJoCo pair solref/solimp to OpenSim's pelvis trajectories (passive, low, drop4)."""
    import jax
    import jax.numpy as jnp
    from scipy.optimize import minimize

    from mjx_posture import make_env
    from mjx_posture.env import Scenario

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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--osim", type=Path, help="path to gait14dof22musc_20170320.osim")
    ap.add_argument("--cache", type=Path, default=Path.home() / ".cache" / "mjx_posture")
    ap.add_argument("--out", type=Path, default=Path("docs/model_validation.md"))
    ap.add_argument("--poses", type=int, default=200, help="random poses for the path check")
    ap.add_argument("--steps", type=int, default=150, help="0.01 s steps per simulation")
    ap.add_argument("--calibrate-mujoco-contact", action="store_true")
    args = ap.parse_args(argv)
    from mjx_posture.modeltools.opensim_ref import OsimModel, fetch_osim

    osim_path = args.osim or fetch_osim(args.cache)
    if not Path(osim_path).is_file():
        raise SystemExit(f"--osim {osim_path}: no such file")
    om = OsimModel(osim_path)
    if args.calibrate_mujoco_contact:
        calibrate_mujoco_contact(om)
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mjx_posture import model as modelmod

    args.out.parent.mkdir(parents=True, exist_ok=True)
    rep = Report(args.out)
    write_header(rep, osim_path)
    mj = modelmod.load_mj_model()
    check_mass(rep, om, mj)
    check_kinematics(rep, om, mj, args.poses, plt)
    check_muscle(rep, om)
    variants = {"MJX default (Hunt-Crossley, 1 ms)": {},
                "2 ms (5 substeps)": dict(substeps=5),
                "0.5 ms (20 substeps)": dict(substeps=20),
                "rigid tendons": dict(tendon="rigid"),
                "MuJoCo contacts": dict(contact="mujoco")}
    _, _, speeds = check_dynamics(rep, om, args.steps, variants, plt)
    write_differences(rep, speeds)
    rep.save()
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
