"""Offscreen MuJoCo video of an episode, muscles coloured by activation.

    python -m mjx_posture.render --run runs/NAME [--checkpoint best_median10]
    python -m mjx_posture.render --pretrained [NAME]   (an agent shipped in the package)
        [--drop 0.02] [--incline-forward 0] [--incline-lateral 0] [--seconds 10]
        [--width 640 --height 480] [--fps 50] --out video.mp4

Colours as in the paper: blue at activation 0, purple at 0.5, red at 1. Headless: uses
``MUJOCO_GL`` if set, else tries EGL, then OSMesa (CPU). The episode is simulated with
MJX, then replayed frame by frame in MuJoCo for rendering.
"""

from __future__ import annotations

import argparse
import importlib
import os
from pathlib import Path

import numpy as np


def activation_rgba(a):
    """(..., 4) colours: blue (0) -> purple (0.5) -> red (1)."""
    a = np.clip(np.asarray(a, float), 0.0, 1.0)[..., None]
    return np.concatenate([a, np.zeros_like(a), 1.0 - a, np.ones_like(a)], axis=-1)


def make_renderer(model, height: int, width: int):
    """A mujoco.Renderer on the first headless OpenGL backend that works."""
    import mujoco
    from mujoco.rendering.classic import gl_context

    wanted = os.environ.get("MUJOCO_GL", "").lower()
    errors = []
    for backend in ([wanted] if wanted else ["egl", "osmesa"]):
        try:
            if backend in ("egl", "osmesa"):
                gl_context.GLContext = importlib.import_module(f"mujoco.{backend}").GLContext
            return mujoco.Renderer(model, height, width)
        except Exception as e:  # noqa: BLE001 - try the next backend, report all
            errors.append(f"{backend}: {e}")
    raise RuntimeError("no headless OpenGL backend worked (install libegl1 libegl-mesa0 "
                       "libgl1-mesa-dri, or libosmesa6 with MUJOCO_GL=osmesa): " + "; ".join(errors))


def render_episode(ep: dict, out: Path, width: int = 640, height: int = 480, fps: int = 50,
                   camera: str = "track") -> Path:
    """Write ``ep`` (from :func:`mjx_posture.eval.trials.record_episode`) as an MP4."""
    import imageio.v2 as imageio
    import mujoco

    from mjx_posture.sim import model as modelmod
    from mjx_posture.sim.scenario import floor_quat

    m = modelmod.load_mj_model()
    d = mujoco.MjData(m)
    sc = ep["scenario"]
    q = np.asarray(floor_quat(np.float32(sc["incline_forward"]), np.float32(sc["incline_lateral"])), float)
    m.geom_quat[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")] = q
    every = max(1, int(round(1.0 / (fps * ep["dt"]))))
    renderer = make_renderer(m, height, width)
    cam = mujoco.MjvCamera()
    if camera == "track":
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.distance, cam.azimuth, cam.elevation = 2.8, 120.0, -10.0
    else:
        cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        cam.fixedcamid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    opt = mujoco.MjvOption()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        real_time_fps = 1.0 / (every * ep["dt"])
        with imageio.get_writer(out, fps=real_time_fps, codec="libx264", quality=7,
                                macro_block_size=8) as writer:
            for t in range(0, len(ep["time"]), every):
                d.qpos[:] = ep["qpos"][t]
                mujoco.mj_forward(m, d)
                m.tendon_rgba[:] = activation_rgba(ep["activation"][t])
                if camera == "track":
                    cam.lookat[:] = d.xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "pelvis")]
                    cam.lookat[2] = 0.8
                renderer.update_scene(d, cam, opt)
                writer.append_data(renderer.render())
    finally:
        renderer.close()
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m mjx_posture.render", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--run", type=Path, help="a training run")
    src.add_argument("--pretrained", nargs="?", const="clone_es", metavar="NAME",
                     help="an agent shipped in the package (default clone_es)")
    ap.add_argument("--checkpoint", default="best_median10")
    ap.add_argument("--seed-index", type=int, default=0, help="which training seed of the run")
    ap.add_argument("--drop", type=float, default=0.02, help="drop height (m)")
    ap.add_argument("--incline-forward", type=float, default=0.0, help="deg, + raises the toes")
    ap.add_argument("--incline-lateral", type=float, default=0.0, help="deg, + raises the left side")
    ap.add_argument("--obs-noise", type=float, default=0.0)
    ap.add_argument("--act-noise", type=float, default=0.0)
    ap.add_argument("--seconds", type=float, default=10.0, help="episode length (stops at a fall)")
    ap.add_argument("--test-seed", type=int, default=10638)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--fps", type=int, default=50)
    ap.add_argument("--camera", default="track", choices=["track", "side", "front"])
    ap.add_argument("--out", type=Path, required=True, help="output .mp4")
    args = ap.parse_args(argv)
    import jax
    import jax.numpy as jnp

    from mjx_posture.learn import checkpoint as ck
    from mjx_posture.sim.env import make_env
    from mjx_posture.sim.scenario import Scenario
    from mjx_posture.eval.trials import record_episode

    if args.pretrained:
        from mjx_posture.eval import pretrained

        try:
            agent, actors, norm, cfg, _ = pretrained.load(args.pretrained)
        except FileNotFoundError as e:
            raise SystemExit(f"--pretrained: {e}") from None
    else:
        have = ck.available(args.run)
        if args.checkpoint not in have:
            raise SystemExit(f"{args.run}: no checkpoint {args.checkpoint!r}; available: {', '.join(have) or 'none'}")
        agent, actors, norm, cfg, _ = ck.load_policy(args.run, args.checkpoint)
    n = jax.tree_util.tree_leaves(actors)[0].shape[0]
    if not 0 <= args.seed_index < n:
        raise SystemExit(f"--seed-index {args.seed_index}: the run has seeds 0..{n - 1}")
    pick = lambda t: jax.tree_util.tree_map(lambda x: jnp.asarray(x[args.seed_index]), t)  # noqa: E731
    env = make_env(cfg.env, time_limit=args.seconds)
    sc = Scenario.make(drop_height=args.drop, incline_forward=np.deg2rad(args.incline_forward),
                       incline_lateral=np.deg2rad(args.incline_lateral), obs_sigma=args.obs_noise,
                       act_sigma=args.act_noise, time_limit=args.seconds)
    ep = record_episode(env, agent, pick(actors), pick(norm), sc, jax.random.PRNGKey(args.test_seed),
                        int(round(args.seconds / env.dt)))
    render_episode(ep, args.out, args.width, args.height, args.fps, args.camera)
    print(f"wrote {args.out} ({len(ep['time']) * env.dt:.2f} s, {'fell' if ep['fell'] else 'stood'})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
