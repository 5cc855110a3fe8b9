"""Validation checks at fixed states: mass and centre of mass, muscle paths (MTU lengths
and moment arms over random poses), and the Thelen muscle itself.

Each check measures the MJCF (or :mod:`mjx_posture.sim.muscle`) against the real OpenSim
(:class:`~.opensim_ref.OsimModel`) and writes its section of the report.
"""

from __future__ import annotations

import numpy as np

from mjx_posture.sim import model_facts as F
from mjx_posture.modeltools import fit
from mjx_posture.modeltools import osim_kinematics as K
from mjx_posture.modeltools.report import Report

LEG = ("hip_flexion", "hip_adduction", "knee_angle", "ankle_angle")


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
        ranges = fit.FIT_RANGES if k % 2 == 0 else fit.STANDING_RANGES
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
            spans = [j for j, c in enumerate(coords) if c[:-2] in fit.spanned(mu[:-2])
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
        labels = sorted({lab for _, _, lab in fit.muscle_sites(mu) if lab != "published"})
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

    from mjx_posture.sim import muscle as mus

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
    rep.w("`mjx_posture.sim.muscle` (float64 here) against OpenSim's `Thelen2003Muscle` on the same "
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
