"""Motion export: an episode as an OpenSim ``.mot`` file and as ``.npz``.

The ``.mot`` follows OpenSim's Storage format: a name line, ``version=1``, ``nRows``,
``nColumns`` (time included), ``inDegrees=yes``, ``endheader``, then a tab-separated
header row (``time`` and the 14 coordinate names) and one row per 0.01 s step.
Rotations are in degrees, translations (pelvis_tx/ty/tz) in metres, so the file loads
unchanged on the OpenSim model. Falls are exported too: failed attempts are useful as
fall-detection data.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mjx_posture.sim.model_facts import BODY_NAMES, COORDINATES, MUSCLE_NAMES

TRANSLATIONS = ("pelvis_tx", "pelvis_ty", "pelvis_tz")


def coordinates(ep: dict) -> np.ndarray:
    """(T, 14) OpenSim coordinates from the recorded MuJoCo qpos (all joints scalar)."""
    from mjx_posture.sim import model as modelmod

    m = modelmod.load_mj_model()
    info = modelmod.make_info(m)
    return np.asarray(ep["qpos"])[:, info.coord_qpos]


def write_mot(path: Path, ep: dict, name: str = "mjx_posture episode") -> Path:
    q = coordinates(ep).copy()
    for j, c in enumerate(COORDINATES):
        if c not in TRANSLATIONS:
            q[:, j] = np.rad2deg(q[:, j])
    t = np.asarray(ep["time"])
    rows = np.column_stack([t, q])
    header = [name, "version=1", f"nRows={rows.shape[0]}", f"nColumns={rows.shape[1]}",
              "inDegrees=yes", "",
              "Units are S.I. units (second, meters, Newtons, ...)",
              "Angles are in degrees.", "", "endheader"]
    lines = header + ["\t".join(("time",) + COORDINATES)]
    lines += ["\t".join(f"{v:.8f}" for v in row) for row in rows]
    Path(path).write_text("\n".join(lines) + "\n")
    return Path(path)


def read_mot(path: Path):
    """(header dict, column names, data) of a .mot file, checking the format."""
    text = Path(path).read_text().splitlines()
    try:
        end = text.index("endheader")
    except ValueError:
        raise ValueError(f"{path}: no 'endheader' line") from None
    header = {}
    for line in text[1:end]:
        if "=" in line:
            k, v = line.split("=", 1)
            header[k.strip()] = v.strip()
    cols = text[end + 1].split("\t")
    data = np.array([[float(x) for x in line.split("\t")] for line in text[end + 2:] if line.strip()])
    return header, cols, data


def write_npz(path: Path, ep: dict) -> Path:
    """Everything of the episode: time, coordinates (rad/m), body poses (OpenSim frame),
    activations, excitations, vertical GRFs, tendon forces, and the coordinator weights of a modular actor."""
    np.savez_compressed(
        path, time=ep["time"], coordinate_names=np.array(COORDINATES), coordinates=coordinates(ep),
        body_names=np.array(("ground",) + BODY_NAMES),
        body_pos=np.asarray(ep["body_pos"]).reshape(len(ep["time"]), 14, 3),
        body_rot=np.asarray(ep["body_rot"]).reshape(len(ep["time"]), 14, 3),
        muscle_names=np.array(MUSCLE_NAMES), activation=ep["activation"], excitation=ep["excitation"],
        grf_vertical=ep["grf"], tendon_force=ep["tendon_force"],
        **({"coordinator_weights": ep["weights"]} if "weights" in ep else {}), fell=ep["fell"], **{f"scenario_{k}": v for k, v in ep["scenario"].items()})
    return Path(path)
