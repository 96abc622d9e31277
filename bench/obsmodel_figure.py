#!/usr/bin/env python3
"""Draw a shipped observation model (one per depth plane) in the manner of the paper's Fig. 2.

For two oculomotor positions (taken from fixations of the shipped calibration run,
recorded in the model file: one straight ahead at the table centre, one on the
right arm's object region):

- A: the table seen from above (robot at the bottom, its left on the left) with the
  camera, the fixation point and the 95 % error ellipses of the 45 relative cells
  of that oculomotor cell, drawn at each cell's middle (outer, open bins: 2.5 cm
  beyond their edge) and magnified 3x;
- B, C, D: objects left of (lateral 10-15 cm), in line with (+-2 cm) and right of
  (10-15 cm) the fixation point, near / at / far from it (depth bins 1-3) at true
  scale: the grey circle is the object (4 cm across, paper Fig. 2), each ellipse
  is where 95 % of its estimates fall, the dot the mean estimate. Solid: cell fitted
  from its own samples; dashed: shrunk toward its neighbours.

It also prints, as JSON lines {"name", "value", "unit"}, how the cells compare with the
paper's Fig. 2 (objects left / right of the fixation point located less accurately than
those in line with it): over the cells fitted from their own samples, at the fixation's
depth (+-3 cm), for the lateral bins 10-15 cm left (7), in line (4) and 10-15 cm right (1),
pooled over the 9 oculomotor cells,

  fig2.<plane>.<group>.bias_depth_mm / .bias_lateral_mm   median cell means (the bias;
                                                      depth positive away from the camera,
                                                      lateral positive to the left)
  fig2.<plane>.<group>.sd_lateral_mm / .sd_depth_mm   median standard deviations
  fig2.<plane>.<group>.error_rms_mm                   median sqrt(|mean|^2 + trace(cov)):
                                                      the rms error of one estimate
  fig2.<plane>.<group>.cells                          data cells pooled

    .venv/bin/python bench/obsmodel_figure.py [--depth-plane table] [--out docs/obsmodel_fig2_table.png]
                                              [--model PATH]
"""
from __future__ import annotations

import _environment  # noqa: F401  (re-runs this script inside the environment when started outside it)

# isort: split
import argparse
import json
import os
import sys

import numpy as np

_ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, os.path.join(_ROOT, "src", "gaze_common"))

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Circle, Ellipse, Rectangle  # noqa: E402

from gaze_common.observation_model import CHI2_2_95, N_CELLS, N_DEPTH, N_LATERAL, ObservationModel, gaze_axes  # noqa: E402,E501
from gaze_common.vocabulary import DEFAULT_DEPTH_PLANE, DEPTH_PLANES  # noqa: E402

TABLE_X, TABLE_Y = (0.12, 0.52), (-0.45, 0.45)          # gaze_sim.world (no pybullet needed here)
CONTAINERS = ((0.26, -0.30), (0.26, 0.30))
CONTAINER_SIZE = 0.10
OBJECT_RADIUS = 0.02
VIEWS = (("straight ahead, table centre", (0.32, 0.0)), ("right object region", (0.26, -0.16)))
GROUPS = (("B: left of the fixation", 7), ("C: in line", 4), ("D: right of the fixation", 1))
DEPTHS = ((1, "near (3-8 cm)", "tab:blue"), (2, "at (+-3 cm)", "tab:green"), (3, "far (3-8 cm)", "tab:red"))
GROUP_COLOURS = {"left": "tab:purple", "inline": "tab:green", "right": "tab:orange"}


def bin_middles(edges, outer=0.025):
    e = np.asarray(edges, dtype=float)
    return np.concatenate([[e[0] - outer], 0.5 * (e[:-1] + e[1:]), [e[-1] + outer]])


def ellipse(ax, centre, cov, scale=1.0, **kw):
    """95 % ellipse of cov (2x2, display coordinates) around centre."""
    w, v = np.linalg.eigh(np.asarray(cov) * scale ** 2)
    w = np.clip(w, 0.0, None)
    angle = np.degrees(np.arctan2(v[1, 1], v[0, 1]))
    width, height = 2.0 * np.sqrt(CHI2_2_95 * w[1]), 2.0 * np.sqrt(CHI2_2_95 * w[0])
    ax.add_patch(Ellipse(centre, width, height, angle=angle, fill=False, **kw))


def gaze_to_display(vec_dl):
    """Gaze-frame (depth, lateral) -> display (x = right, y = far)."""
    d, lat = vec_dl[..., 0], vec_dl[..., 1]
    return np.stack([-lat, d], axis=-1)


def cov_gaze_to_display(cov):
    t = np.array([[0.0, -1.0], [1.0, 0.0]])      # display = t @ (d, l)
    return t @ cov @ t.T


def pick_view(model, target_xy):
    rows = model.meta.get("calibration", {}).get("fixations", [])
    cols = model.meta["calibration"]["fixation_columns"]
    arr = np.array([[r[cols.index(k)] for k in ("fix_x", "fix_y", "cam_x", "cam_y", "cam_z")]
                    for r in rows], dtype=float)
    i = int(np.argmin(np.hypot(arr[:, 0] - target_xy[0], arr[:, 1] - target_xy[1])))
    fix = np.array([arr[i, 0], arr[i, 1], -0.12])
    return arr[i, 2:5], fix


def draw_map(ax, model, cam, fix, title):
    u, az, el = gaze_axes(cam, fix)
    lat_axis = np.array([-u[1], u[0]])
    ax.add_patch(Rectangle((-TABLE_Y[1], TABLE_X[0]), TABLE_Y[1] - TABLE_Y[0], TABLE_X[1] - TABLE_X[0],
                           color="burlywood", alpha=0.35, lw=0))
    for cx, cy in CONTAINERS:
        ax.add_patch(Rectangle((-cy - CONTAINER_SIZE / 2, cx - CONTAINER_SIZE / 2), CONTAINER_SIZE,
                               CONTAINER_SIZE, fill=False, color="tab:blue", lw=1))
    lm, dm = bin_middles(model.edges["lateral"]), bin_middles(model.edges["depth"])
    ocu = model.cell_index(cam, fix, fix[None, :2])[0] // (N_LATERAL * N_DEPTH)
    for li in range(N_LATERAL):
        group = "inline" if li == 4 else ("left" if li > 4 else "right")
        for di in range(N_DEPTH):
            p = fix[:2] + dm[di] * u + lm[li] * lat_axis
            cell = ocu * N_LATERAL * N_DEPTH + li * N_DEPTH + di
            mean, cov = model.error_mean_cov(cam, fix, p[None])
            ls = {"data": "-", "shrunk": "--", "parent": ":"}[model.fills[cell]]
            ax.plot(-p[1], p[0], ".", color="grey", ms=2)
            m = p + 3.0 * mean[0]
            c = np.array([[cov[0, 1, 1], -cov[0, 0, 1]], [-cov[0, 0, 1], cov[0, 0, 0]]])  # (x,y)->(-y,x)
            ellipse(ax, (-m[1], m[0]), c, scale=3.0, color=GROUP_COLOURS[group], lw=0.9, ls=ls)
    ax.plot(-cam[1], cam[0], "k^", ms=7, label="camera (right eye)")
    ax.plot(-fix[1], fix[0], "k+", ms=12, mew=2, label="fixation point")
    ax.set_xlim(-TABLE_Y[1] - 0.02, -TABLE_Y[0] + 0.02)
    ax.set_ylim(cam[0] - 0.06 if cam[0] < TABLE_X[0] else TABLE_X[0] - 0.06, TABLE_X[1] + 0.03)
    ax.set_aspect("equal")
    ax.set_xlabel("-y (m): robot's right ->")
    ax.set_ylabel("x (m): forward")
    ax.set_title(f"A: {title}\naz {np.degrees(az):.0f} deg, el {np.degrees(el):.0f} deg "
                 f"(oculomotor cell {ocu}); ellipses x3", fontsize=9)
    for group, colour in GROUP_COLOURS.items():
        ax.plot([], [], color=colour, lw=1, label={"inline": "in line"}.get(group, group) + " cells")
    ax.plot([], [], color="grey", lw=1, ls="--", label="shrunk (few samples)")
    ax.plot([], [], color="grey", lw=1, ls=":", label="no sample: parent's")
    ax.legend(loc="upper left", fontsize=7, framealpha=0.8)


def panel_limit_mm(model, views):
    """Half-width (mm) of panels B-D, one for the whole figure so they compare: 25 mm, or
    more where a drawn cell's 95 % ellipse around its mean reaches further."""
    reach = 0.0
    for cam, fix in views:
        ocu = model.cell_index(cam, fix, fix[None, :2])[0] // (N_LATERAL * N_DEPTH)
        for _, lat_bin in GROUPS:
            for di, _, _ in DEPTHS:
                cell = ocu * N_LATERAL * N_DEPTH + lat_bin * N_DEPTH + di
                r = np.abs(model.means[cell]) + np.sqrt(CHI2_2_95 * np.diag(model.covs[cell]))
                reach = max(reach, float(r.max()) * 1000)
    return max(25.0, 5.0 * np.ceil(1.1 * reach / 5.0))


def draw_group(ax, model, cam, fix, title, lat_bin, lim_mm):
    ocu = model.cell_index(cam, fix, fix[None, :2])[0] // (N_LATERAL * N_DEPTH)
    ax.add_patch(Circle((0, 0), OBJECT_RADIUS * 1000, color="lightgrey", zorder=0))
    ax.plot(0, 0, "k+", ms=6)
    for di, label, colour in DEPTHS:
        cell = ocu * N_LATERAL * N_DEPTH + lat_bin * N_DEPTH + di
        mean = gaze_to_display(model.means[cell]) * 1000
        cov = cov_gaze_to_display(model.covs[cell]) * 1e6
        ls = {"data": "-", "shrunk": "--", "parent": ":"}[model.fills[cell]]
        sd = np.sqrt(np.diag(model.covs[cell])) * 1000
        ellipse(ax, mean, cov, color=colour, lw=1.5, ls=ls,
                label=f"{label}: n={model.counts[cell]}, sd {sd[0]:.1f}/{sd[1]:.1f} mm")
        ax.plot(*mean, "o", color=colour, ms=3)
    ax.set_xlim(-lim_mm, lim_mm)
    ax.set_ylim(-lim_mm, lim_mm)
    ax.set_aspect("equal")
    ax.axhline(0, color="grey", lw=0.3)
    ax.axvline(0, color="grey", lw=0.3)
    ax.set_xlabel("lateral error (mm), right ->")
    ax.set_ylabel("depth error (mm), far ->")
    ax.set_title(title, fontsize=9)
    ax.legend(loc="lower left", fontsize=7, title="sd depth / lateral", title_fontsize=7, framealpha=0.85)


def fig2_comparison(model, plane):
    """Print the Fig. 2 comparison figures (module docstring)."""
    _, _, lat, dep = ObservationModel.split_index(np.arange(N_CELLS))
    data = model.fills == "data"
    for name, lat_bin in (("left", 7), ("in_line", 4), ("right", 1)):
        sel = data & (lat == lat_bin) & (dep == 2)
        sd = np.sqrt(np.diagonal(model.covs[sel], axis1=1, axis2=2)) * 1000
        rms = np.sqrt((model.means[sel] ** 2).sum(axis=1) + np.trace(model.covs[sel], axis1=1, axis2=2)) * 1000
        for stat, value, unit in (("bias_depth_mm", np.median(model.means[sel, 0]) * 1000, "mm"),
                                  ("bias_lateral_mm", np.median(model.means[sel, 1]) * 1000, "mm"),
                                  ("sd_lateral_mm", np.median(sd[:, 1]), "mm"),
                                  ("sd_depth_mm", np.median(sd[:, 0]), "mm"),
                                  ("error_rms_mm", np.median(rms), "mm"),
                                  ("cells", int(sel.sum()), "cells")):
            print(json.dumps({"name": f"fig2.{plane}.{name}.{stat}",
                              "value": value if unit == "cells" else round(float(value), 2), "unit": unit}))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--depth-plane", choices=DEPTH_PLANES, default=DEFAULT_DEPTH_PLANE)
    ap.add_argument("--out", default=None, help="default docs/obsmodel_fig2_<plane>.png")
    ap.add_argument("--model", default=None, help="model file (default: the plane's shipped one)")
    args = ap.parse_args()
    model = ObservationModel.load(args.model, depth_plane=None if args.model else args.depth_plane)
    plane = model.depth_plane or args.depth_plane
    if args.out is None:
        args.out = os.path.join(_ROOT, "docs", f"obsmodel_fig2_{plane}.png")
    fig, axes = plt.subplots(len(VIEWS), 4, figsize=(17, 4.4 * len(VIEWS)),
                             gridspec_kw={"width_ratios": [1.5, 1, 1, 1]})
    views = [pick_view(model, target) for _, target in VIEWS]
    lim = panel_limit_mm(model, views)
    for row, (title, _), (cam, fix) in zip(np.atleast_2d(axes), VIEWS, views):
        draw_map(row[0], model, cam, fix, f"{title}, fixation ({fix[0]:.2f}, {fix[1]:.2f})")
        for ax, (gtitle, lat_bin) in zip(row[1:], GROUPS):
            span = "10-15 cm" if lat_bin != 4 else "within 2 cm"
            draw_group(ax, model, cam, fix, f"{gtitle} ({span})", lat_bin, lim)
    fig.suptitle(f"Observation model of the {plane} depth plane learnt from the simulator's camera "
                 "(60 x 40 deg, k = 1): 95 % ellipses "
                 f"of the estimate error; {int((model.fills == 'data').sum())}/405 cells with data, "
                 f"{model.meta.get('n_samples')} samples, seed {model.meta.get('seed')}; "
                 f"sd floor {1000 * float(model.meta.get('cov_floor_m', 0.001)):.1f} mm", fontsize=11)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    fig.savefig(args.out, dpi=100)
    print(f"wrote {args.out}", file=sys.stderr)
    fig2_comparison(model, plane)
    return 0


if __name__ == "__main__":
    sys.exit(main())
