"""``python -m pendubot_gym.lab phase-portrait``: the zero dynamics' phase portrait (Fig. 2).

Shoji, Sekiguchi & Sampei, Fig. 2 ("integral curve of the zero dynamics"), for the
elbow held at ``theta2d``: level sets of the first integral (43) in the
``(theta1, dtheta1)`` plane, the separatrices through the saddles (red: the largest
periodic motions), saddles (x), centres (o) and representative points (triangles),
the states that escape in finite time (shaded), Theorem 1's escape speed (dashed), and
zero-dynamics trajectories integrated numerically (solve_ivp) on top: by default the
paper's two starts theta1 = -0.59 and -0.40 at rest, and two starts faster than the
escape speed, one towards the escape and one away from it. Writes one PNG (``--out``)
and prints what it found.
"""

from __future__ import annotations

import argparse
import math
import re
import sys

import numpy as np

from pendubot_gym.analysis import throw as zd
from pendubot_gym.io import atomic_path, check_writable
from pendubot_gym.models import pendubot as pb

#: The widest window of theta1 the command draws (rad): 20 periods of the potential.
MAX_WIDTH = 40 * math.pi
_PI_RE = re.compile(r"^([+-]?)(\d*\.?\d*)\*?pi(?:/(\d*\.?\d+))?$")


def parse_angle(text: str) -> float:
    """An angle in rad: a number, or a multiple of pi such as ``-pi/2``, ``3pi/4``, ``0.5*pi``."""
    s = text.strip().replace(" ", "")
    try:
        value = float(s)
    except ValueError:
        m = _PI_RE.match(s)
        if m is None:
            raise argparse.ArgumentTypeError(f"not an angle: {text!r}") from None
        sign, coef, den = m.groups()
        if den is not None and float(den) == 0:
            raise argparse.ArgumentTypeError(f"not an angle (divided by 0): {text!r}") from None
        value = (-1.0 if sign == "-" else 1.0) * float(coef or 1.0) * math.pi / float(den or 1.0)
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"angle must be finite, got {text!r}")
    return value


def parse_start(text: str) -> tuple[float, float]:
    """A start ``Z,DZ`` (rad, rad/s) of the zero dynamics."""
    parts = text.split(",")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"a start is Z,DZ (rad, rad/s), got {text!r}")
    z, dz = parse_angle(parts[0]), float(parts[1])
    if not math.isfinite(dz):
        raise argparse.ArgumentTypeError(f"DZ must be finite, got {text!r}")
    return z, dz


def _in_window(values, lo, hi):
    return [v for v in values if lo <= v <= hi]


def explosive_mask(model: zd.ZeroDynamics, z, dz) -> np.ndarray:
    """Boolean array (shape of ``z``, ``dz`` broadcast): the states that escape in finite time.

    Vectorised form of :meth:`ZeroDynamics.classify`: the level is above that of the first
    saddle at or beyond ``z`` in the escape direction (all saddles have ``U(z_s) = U(z_s(0))``).
    """
    z, dz = np.broadcast_arrays(np.asarray(z, float), np.asarray(dz, float))
    s = model.escape_direction
    if s == 0:
        return np.zeros(z.shape, dtype=bool)
    s0 = model.saddle(0)
    m = (z - s0) / (2 * math.pi)
    zs = s0 + 2 * math.pi * (np.ceil(m) if s > 0 else np.floor(m))
    return model.relative_level(z, dz, zs) > float(model.potential(s0))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m pendubot_gym.lab phase-portrait",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("--preset", default="shoji", help="parameter preset (default shoji)")
    ap.add_argument(
        "--without-ball",
        action="store_true",
        help="leave the ball out (m_b = 0; the paper's eq. 53 was computed so)",
    )
    ap.add_argument(
        "--theta2d",
        type=parse_angle,
        default=-math.pi / 2,
        help="held elbow angle in rad, a number or a multiple of pi; write negative "
        "ones as --theta2d=-pi/2 (default -pi/2)",
    )
    ap.add_argument("--zmin", type=parse_angle, help="left edge in rad (default centre - 2 pi)")
    ap.add_argument("--zmax", type=parse_angle, help="right edge in rad (default centre + 2 pi)")
    ap.add_argument(
        "--dzmax", type=float, help="speed range +-DZMAX in rad/s (default 3x the escape speed)"
    )
    ap.add_argument(
        "--start",
        type=parse_start,
        action="append",
        metavar="Z,DZ",
        help="a trajectory to simulate (repeatable; replaces the default starts)",
    )
    ap.add_argument("--dpi", type=int, default=120, help="PNG resolution (default 120)")
    ap.add_argument(
        "--out", default="runs/phase_portrait.png", help="PNG to write (default %(default)s)"
    )
    args = ap.parse_args(argv)

    try:
        params = pb.PendubotParams.preset(args.preset)
        if args.without_ball:
            if params.physical is None:
                ap.error(f"preset {args.preset!r} has no physical parameters to drop a ball from")
            params = params.physical.without_ball().to_params(name=f"{args.preset} without ball")
        model = zd.zero_dynamics(params, args.theta2d)
    except ValueError as e:
        ap.error(str(e))
    zc0 = model.centre(0)
    zmin = zc0 - 2 * math.pi if args.zmin is None else args.zmin
    zmax = zc0 + 2 * math.pi if args.zmax is None else args.zmax
    vs = model.escape_speed_bound
    dzmax = args.dzmax if args.dzmax is not None else (3 * vs if math.isfinite(vs) else 25.0)
    if not (zmax > zmin and dzmax > 0 and math.isfinite(dzmax)) or args.dpi <= 0:
        ap.error("need --zmax > --zmin, a finite --dzmax > 0 and --dpi > 0")
    if zmax - zmin > MAX_WIDTH:
        ap.error(
            f"--zmax - --zmin is {zmax - zmin:.6g} rad: at most 40 pi ({MAX_WIDTH:.6g} rad, 20 "
            "periods of the potential; each saddle in the window is one more contour)"
        )
    try:
        check_writable(args.out, ".png")
    except ValueError as e:
        ap.error(f"--out: {e}; choose another path")
    if args.start is not None:
        starts = args.start
    else:
        starts = [(z0, dz0) for z0, dz0, _ in zd.PAPER_STARTS.values()]
        if math.isfinite(vs):
            sgn = model.escape_direction
            starts += [(zc0, 1.1 * sgn * vs), (zc0 + 2.0 * sgn, -1.1 * sgn * vs)]

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    z = np.linspace(zmin, zmax, 900)
    dz = np.linspace(-dzmax, dzmax, 700)
    Z, DZ = np.meshgrid(z, dz)
    fig, ax = plt.subplots(figsize=(12.5, 6.5))
    ax.contourf(
        Z, DZ, explosive_mask(model, Z, DZ).astype(float), levels=[0.5, 1.5], colors=["#fbe3e1"]
    )

    # Level sets through a comb of seeds: at rest along the window, and up the centre's line.
    seeds = [(zj, 0.0) for zj in np.linspace(zmin, zmax, 27)]
    seeds += [(zc0, v) for v in np.linspace(-dzmax, dzmax, 12) if v != 0.0]
    for zj, vj in seeds:
        phi = model.relative_level(Z, DZ, zj) - float(model.relative_level(zj, vj, zj))
        ax.contour(Z, DZ, phi, levels=[0.0], colors="0.6", linewidths=0.6)
    n_lo = math.floor((zmin - model.saddle(0)) / (2 * math.pi)) - 1
    n_hi = math.ceil((zmax - model.saddle(0)) / (2 * math.pi)) + 1
    ns = range(n_lo, n_hi + 1)
    sad = _in_window([model.saddle(n) for n in ns], zmin, zmax)
    cen = _in_window([model.centre(n) for n in ns], zmin, zmax)
    for zs in sad:
        phi = model.relative_level(Z, DZ, zs) - float(model.potential(zs))
        ax.contour(Z, DZ, phi, levels=[0.0], colors="tab:red", linewidths=1.6)
    rep = []
    if model.beta != 0:
        rep = _in_window([model.representative_point(n) for n in ns], zmin, zmax)
    ax.plot(sad, np.zeros(len(sad)), "kx", ms=10, mew=2)
    ax.plot(cen, np.zeros(len(cen)), "o", mfc="white", mec="k", ms=8, mew=1.5)
    ax.plot(rep, np.zeros(len(rep)), "^", mfc="white", mec="k", ms=9, mew=1.5)
    if math.isfinite(vs) and vs < dzmax:
        for sgn in (-1, 1):
            ax.axhline(sgn * vs, color="k", ls="--", lw=0.8)

    results = []
    colours = ["tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:olive"]
    handles = [
        Patch(facecolor="#fbe3e1", label="escapes in finite time"),
        Line2D([], [], color="tab:red", lw=1.6, label="separatrices"),
        Line2D([], [], color="0.6", lw=0.6, label="level sets of I (43)"),
        Line2D([], [], color="k", ls="--", lw=0.8, label=f"escape speed {vs:.3f} rad/s (Thm 1)"),
        Line2D([], [], ls="", marker="x", color="k", mew=2, label="saddles (50)"),
        Line2D([], [], ls="", marker="o", mfc="white", mec="k", label="centres (51)"),
        Line2D([], [], ls="", marker="^", mfc="white", mec="k", label="representative points"),
    ]
    for i, (z0, dz0) in enumerate(starts):
        c = model.classify(z0, dz0)
        if c.kind == "periodic":
            t_max = 1.02 * c.period if math.isfinite(c.period) else 20.0
        elif c.kind == "explosive":
            t_max = c.escape_time + 1.0
        else:
            t_max = 10.0
        tr = model.integrate(
            z0, dz0, t_max, speed_limit=max(2 * dzmax, 1.01 * abs(dz0) + 1), max_step=0.005
        )
        colour = colours[i % len(colours)]
        ax.plot(tr.z, tr.dz, color=colour, lw=1.8)
        ax.plot([z0], [dz0], "o", color=colour, ms=5)
        what = (
            f"escapes at {c.escape_time:.3f} s"
            if c.kind == "explosive"
            else (f"period {c.period:.3f} s" if c.kind == "periodic" else c.kind)
        )
        handles.append(
            Line2D([], [], color=colour, lw=1.8, label=f"({z0:.2f}, {dz0:.2f}): {c.kind}, {what}")
        )
        results.append((z0, dz0, c, tr))
    ax.set_xlim(zmin, zmax)
    ax.set_ylim(-dzmax, dzmax)
    ax.set_xlabel("z = theta1 [rad]")
    ax.set_ylabel("dz/dt = dtheta1/dt [rad/s]")
    ball = f"ball {params.physical.mb:g} kg" if params.physical is not None else params.units
    ax.set_title(
        f"Zero dynamics (37), theta2d = {args.theta2d:.4f} rad, {params.name} "
        f"({ball}): alpha(0) = {model.alpha:.4g}, beta(0) = {model.beta:.4g}"
    )
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.tight_layout()
    with atomic_path(args.out) as tmp:
        fig.savefig(tmp, format="png", dpi=args.dpi)
    plt.close(fig)

    print(
        f"zero dynamics of {params.name} ({ball}), theta2d = {args.theta2d:.6f} rad: "
        f"alpha(0) = {model.alpha:.6g}, beta(0) = {model.beta:.6g}, D_gamma = {model.d_gamma:.6g}"
    )
    print("saddles  " + " ".join(f"{v:.6f}" for v in sad))
    print("centres  " + " ".join(f"{v:.6f}" for v in cen))
    print("repr. pt " + " ".join(f"{v:.6f}" for v in rep))
    print(f"escape speed bound (Theorem 1) {vs:.6f} rad/s")
    for z0, dz0, c, tr in results:
        if c.kind == "explosive":
            extra = f"escape time {c.escape_time:.6f} s (simulated: |dz| > {2 * dzmax:g} at "
            extra += f"{tr.t_escape:.6f} s)"
        elif c.kind == "periodic":
            extra = f"period {c.period:.6f} s, theta1 in [{c.turning_points[0]:.6f}, "
            extra += f"{c.turning_points[1]:.6f}]"
        else:
            extra = "unbounded in infinite time"
        print(f"start ({z0:.4f}, {dz0:.4f}): {c.kind}; {extra}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
