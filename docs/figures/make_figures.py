"""Regenerate the validation figures of docs/validation.md (needs matplotlib: pip install -e .[plot]).

    python docs/figures/make_figures.py [--only dam_break,hydrostatic] [--out docs/figures]
    python docs/figures/make_figures.py --only paper_method [--paper-run P.nc --plain-run Q.nc]
    python docs/figures/make_figures.py --only dam_break_3d,hydrostatic_3d   # ~4 min, one core
    python docs/figures/make_figures.py --only die_cavity_dummy              # ~40 s, 2 threads
    python docs/figures/make_figures.py --only dam_break_convergence [--study out/ablation/convergence]

Each case runs from its config in configs/ (the same settings as tests/validation) and writes
a PNG plus a JSON of the plotted numbers beside it.
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402

import sphkit  # noqa: E402
from sphkit.analysis.metrics import front_position, hydrostatic_errors  # noqa: E402
from sphkit.analysis.references import koshizuka_oka_front, martin_moyce_front  # noqa: E402
from sphkit.config import load_config  # noqa: E402
from sphkit.config.loading import validate_config  # noqa: E402
from sphkit.engine import Simulation  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def run(config, overrides, tmp):
    out = Path(tmp) / (Path(config).stem + "_" + str(abs(hash(tuple(overrides)))) + ".nc")
    cfg = load_config(ROOT / config, [*overrides, f"output.path={out}"])
    summary = Simulation(cfg).run(progress=False, log=lambda m: None)
    return cfg, sphkit.open_run(out), summary


def dam_break(outdir, tmp, fine=False):
    Ts = math.sqrt(2 * 9.81 / 1.0)
    variants = {"dx = 0.02, h = 1.3dx (validation test)": ["case.dx=0.02"]}
    if fine:
        variants["dx = 0.01, h = 1.3dx"] = ["case.dx=0.01"]
    fig, ax = plt.subplots(figsize=(6, 4))
    mm = martin_moyce_front()
    ko = koshizuka_oka_front()
    ax.plot(mm[:, 0], mm[:, 1], "ks", mfc="none", label="Martin & Moyce 1952 (exp.)")
    ax.plot(ko[:, 0], ko[:, 1], "k^", mfc="none", label="Koshizuka & Oka 1996 (exp.)")
    numbers = {}
    for label, ov in variants.items():
        cfg, ds, summary = run("configs/dam_break.yaml", [*ov, f"integrator.t_end={3.0 / Ts}",
                                                          f"output.every={0.05 / Ts}"], tmp)
        T = ds.time.values * Ts
        Z = front_position(ds)
        ax.plot(T, Z, "-", label=f"sphkit {label}")
        numbers[label] = {"T": T.round(3).tolist(), "Z": Z.round(4).tolist(),
                          "wall_s": summary["wall_seconds"], "particles": summary["particles"]}
    ax.set_xlabel("T = t √(2g/L)")
    ax.set_ylabel("Z = x_front / L")
    ax.set_xlim(0, 3.1)
    ax.set_ylim(1, 4)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("2-D dam break, column L × 2L: surge front")
    fig.tight_layout()
    fig.savefig(outdir / "dam_break_front.png", dpi=120)
    (outdir / "dam_break_front.json").write_text(json.dumps(numbers, indent=1))


def hydrostatic(outdir, tmp):
    cfg, ds, summary = run("configs/hydrostatic_tank.yaml", [], tmp)
    H, g = cfg.case.depth, cfg.case.gravity
    fl = ds.tag.values == 0
    y = ds.position.values[-1][fl][:, 1]
    p = ds.pressure.values[-1][fl]
    fig, axs = plt.subplots(1, 2, figsize=(9, 4))
    axs[0].plot(p / (1000 * g * H), y / H, ".", ms=2, label="sphkit particles, t = 20√(H/g)")
    yy = np.linspace(0, H, 50)
    axs[0].plot((H - yy) / H, yy / H, "k-", label="ρ0 g (H − y)")
    axs[0].set_xlabel("p / (ρ0 g H)")
    axs[0].set_ylabel("y / H")
    axs[0].legend(fontsize=8)
    errs = [hydrostatic_errors(ds, k, depth=H, gravity=g, tank_width=cfg.case.tank[0]) for k in range(ds.time.size)]
    t = ds.time.values / math.sqrt(H / g)
    axs[1].semilogy(t, [e["Linf_interior"] for e in errs], label="L∞ interior")
    axs[1].semilogy(t, [e["L1_interior"] for e in errs], label="L1 interior")
    axs[1].semilogy(t, [e["Linf_below_surface"] for e in errs], label="L∞ all > 3dx below surface")
    axs[1].set_xlabel("t / √(H/g)")
    axs[1].set_ylabel("pressure error / (ρ0 g H)")
    axs[1].set_ylim(1e-4, 1)  # t = 0 (exact hydrostatic start, ~1e-14) is off the scale
    axs[1].legend(fontsize=8)
    axs[1].grid(alpha=0.3)
    fig.suptitle(f"Hydrostatic tank, {cfg.kernel.kind} h = {cfg.kernel.h_factor} dx, {cfg.boundary.kind} walls")
    fig.tight_layout()
    fig.savefig(outdir / "hydrostatic_tank.png", dpi=120)
    (outdir / "hydrostatic_tank.json").write_text(json.dumps({"final": errs[-1], "wall_s": summary["wall_seconds"]}, indent=1))


def paper_method(outdir, tmp, paper_run=None, plain_run=None):
    """The paper's method (configs/dam_break_paper_method.yaml, dx = 0.01, to T = 8) beside
    the plain method at the same dx: front, fluid density range and highest fluid particle.
    Slow (~20 min on 2 cores); ``paper_run``/``plain_run`` reuse existing netCDF files (e.g.
    those of ``pytest -m slow tests/validation/test_paper_method.py``)."""
    Ts = math.sqrt(2 * 9.81 / 1.0)
    if paper_run is None:
        paper = run("configs/dam_break_paper_method.yaml", [], tmp)[1]
    else:
        paper = sphkit.open_run(paper_run)
    if plain_run is None:
        plain = run("configs/dam_break.yaml", ["case.dx=0.01", "corrector.kind=none", "diffusion.kind=none",
                                               f"integrator.t_end={3.0 / Ts}", f"output.every={0.1 / Ts}"], tmp)[1]
    else:
        plain = sphkit.open_run(plain_run)
    fig, axs = plt.subplots(1, 3, figsize=(14, 4))
    mm = martin_moyce_front()
    axs[0].fill_between(mm[:, 0], 0.8 * mm[:, 1], 1.2 * mm[:, 1], color="0.85", label="Martin & Moyce ± 20 %")
    axs[0].plot(mm[:, 0], mm[:, 1], "ks", mfc="none", label="Martin & Moyce 1952 (exp., n² = 2)")
    numbers = {}
    for label, ds in (("plain (dummy walls, no corrector/filter/diffusion)", plain),
                      ("paper: KGC + Shepard/30 + coupled dynamic", paper)):
        T = ds.time.values * Ts
        Z = front_position(ds)
        axs[0].plot(T, Z, "-", label=f"sphkit dx = 0.01 m, {label}")
        numbers[label] = {"T": T.round(3).tolist(), "Z": Z.round(4).tolist()}
    axs[0].axvline(2.5, color="0.5", ls="--", lw=1)
    axs[0].set_xlim(0, 3.4)
    axs[0].set_ylim(1, 4.3)
    axs[0].set_xlabel("T = t √(2g/L)")
    axs[0].set_ylabel("Z = x_front / L")
    axs[0].legend(fontsize=7)
    axs[0].set_title("surge front")
    T = paper.time.values * Ts
    rho0 = 1000.0
    axs[1].fill_between(T, 100 * (paper.density_min.values / rho0 - 1), 100 * (paper.density_max.values / rho0 - 1),
                        color="C1", alpha=0.5, label="fluid density range, paper's method")
    axs[1].axhline(5, color="k", ls=":", lw=1)
    axs[1].axhline(-5, color="k", ls=":", lw=1, label="± 5 % (requirement)")
    axs[1].set_xlabel("T")
    axs[1].set_ylabel("ρ/ρ0 − 1 [%]")
    axs[1].legend(fontsize=7)
    axs[1].set_title("fluid density")
    fl = paper.tag.values == 0
    y = np.where(paper.lost.values[:, fl].astype(bool), -np.inf, paper.position.values[:, fl, 1])
    axs[2].plot(T, y.max(axis=1), "C1-", label="highest fluid particle")
    axs[2].axhline(3.0, color="k", lw=1, label="tank walls (3 m)")
    axs[2].plot(T, paper.n_lost.values, "C3--", label="particles lost (count)")
    axs[2].set_xlabel("T")
    axs[2].set_ylabel("y [m] / count")
    axs[2].legend(fontsize=7)
    axs[2].set_title("run-up jet and losses")
    fig.suptitle("2-D dam break, dx = 0.01 m, the paper's method to T = 8")
    fig.tight_layout()
    fig.savefig(outdir / "dam_break_paper_method.png", dpi=110)
    numbers["paper density range"] = [float(paper.density_min.min()), float(paper.density_max.max())]
    numbers["paper highest particle [m]"] = float(y.max())
    numbers["paper max n_lost"] = int(paper.n_lost.max())
    (outdir / "dam_break_paper_method.json").write_text(json.dumps(numbers, indent=1))


def dam_break_3d(outdir, tmp):
    """configs/dam_break_3d.yaml (column a × a × 2a across a 0.1 m channel, dx = 0.005 m) and
    its 2-D twin (dam_break_2d, column [a, 2a], tank [Lx, Lz], every other section the same),
    as tests/validation/test_3d.py runs them: front Z = x/a against T = t √(2g/a)."""
    cfg3, ds3, s3 = run("configs/dam_break_3d.yaml", [], tmp)
    data = cfg3.model_dump(mode="json")
    c = cfg3.case
    data["case"] = {"kind": "dam_break_2d", "dx": c.dx, "gravity": c.gravity,
                    "column": [c.column[0], c.column[2]], "tank": [c.tank[0], c.tank[2]]}
    data["output"]["path"] = str(Path(tmp) / "dam_break_3d_2d_twin.nc")
    cfg2 = validate_config(data)
    s2 = Simulation(cfg2).run(progress=False, log=lambda m: None)
    ds2 = sphkit.open_run(cfg2.output.path)
    a, dx, yc = c.column[0], c.dx, 0.5 * c.tank[1]
    Ts = math.sqrt(2 * c.gravity / a)
    curves = {
        f"3-D, mid-width (|y − Ly/2| < dx), {s3['particles']} particles": (ds3, front_position(ds3, y_band=(yc - dx, yc + dx))),
        "3-D, whole breadth": (ds3, front_position(ds3)),
        f"2-D, same column and method, {s2['particles']} particles": (ds2, front_position(ds2)),
    }
    fig, ax = plt.subplots(figsize=(6, 4))
    mm = martin_moyce_front()
    ax.fill_between(mm[:, 0], mm[:, 1], 1.2 * mm[:, 1], color="0.85", label="Martin & Moyce … +20 %")
    ax.plot(mm[:, 0], mm[:, 1], "ks", mfc="none", label="Martin & Moyce 1952 (exp., n² = 2)")
    numbers = {"wall_s": {"3d": s3["wall_seconds"], "2d": s2["wall_seconds"]}}
    for (label, (ds, x)), style in zip(curves.items(), ("C0-", "C0:", "C1--")):
        T = ds.time.values * Ts
        ax.plot(T, x / a, style, label=f"sphkit dx = {dx:g} m, {label}")
        numbers[label] = {"T": T.round(3).tolist(), "Z": (x / a).round(4).tolist()}
    for Tc in (1.0, 1.5, 2.0, 2.5):
        ax.axvline(Tc, color="0.7", lw=0.5)
    ax.set_xlabel("T = t √(2g/a)")
    ax.set_ylabel("Z = x_front / a")
    ax.set_xlim(0, 2.6)
    ax.set_ylim(0.8, 3.8)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(f"3-D dam break, column a × a × 2a (a = {a:g} m) across the channel: surge front")
    ax.title.set_fontsize(9)
    fig.tight_layout()
    fig.savefig(outdir / "dam_break_3d_front.png", dpi=120)
    (outdir / "dam_break_3d_front.json").write_text(json.dumps(numbers, indent=1))


def hydrostatic_3d(outdir, tmp):
    """configs/hydrostatic_tank_3d.yaml: pressure against depth at t = 20 √(H/g) and the
    errors over time (as ``hydrostatic``, height z)."""
    cfg, ds, summary = run("configs/hydrostatic_tank_3d.yaml", [], tmp)
    H, g = cfg.case.depth, cfg.case.gravity
    Lx, Ly, _ = cfg.case.tank
    fl = ds.tag.values == 0
    z = ds.position.values[-1][fl][:, 2]
    p = ds.pressure.values[-1][fl]
    fig, axs = plt.subplots(1, 2, figsize=(9, 4))
    axs[0].plot(p / (1000 * g * H), z / H, ".", ms=2, label="sphkit particles, t = 20√(H/g)")
    zz = np.linspace(0, H, 50)
    axs[0].plot((H - zz) / H, zz / H, "k-", label="ρ0 g (H − z)")
    axs[0].set_xlabel("p / (ρ0 g H)")
    axs[0].set_ylabel("z / H")
    axs[0].legend(fontsize=8)
    errs = [hydrostatic_errors(ds, k, depth=H, gravity=g, tank_width=Lx, tank_breadth=Ly) for k in range(ds.time.size)]
    t = ds.time.values / math.sqrt(H / g)
    axs[1].semilogy(t, [e["Linf_interior"] for e in errs], label="L∞ interior")
    axs[1].semilogy(t, [e["L1_interior"] for e in errs], label="L1 interior")
    axs[1].semilogy(t, [e["Linf_below_surface"] for e in errs], label="L∞ all > 3dx below surface")
    axs[1].set_xlabel("t / √(H/g)")
    axs[1].set_ylabel("pressure error / (ρ0 g H)")
    axs[1].set_ylim(1e-4, 1)  # t = 0 (exact hydrostatic start) is off the scale
    axs[1].legend(fontsize=8)
    axs[1].grid(alpha=0.3)
    fig.suptitle(f"3-D hydrostatic tank {Lx:g} × {Ly:g} m, H = {H:g} m, dx = {cfg.case.dx:g} m, "
                 f"{cfg.kernel.kind} h = {cfg.kernel.h_factor} dx, {cfg.boundary.kind} walls")
    fig.tight_layout()
    fig.savefig(outdir / "hydrostatic_tank_3d.png", dpi=120)
    (outdir / "hydrostatic_tank_3d.json").write_text(json.dumps(
        {"final": errs[-1], "wall_s": summary["wall_seconds"], "particles": summary["particles"],
         "density_range": [float(ds.density_min.min()), float(ds.density_max.max())]}, indent=1))


def die_cavity_dummy(outdir, tmp):
    """The die cavity at dx = 1 mm with dummy walls: speed at the four frames of the case."""
    from sphkit.io.plotting import render_frame

    cfg, ds, _ = run("configs/die_cavity.yaml", ["boundary.kind=dummy", "boundary.layers=auto"], tmp)
    fig, axes = plt.subplots(2, 2, figsize=(10.4, 8.0), dpi=80)
    for ax, t in zip(axes.ravel(), (7.152e-3, 25.032e-3, 39.336e-3, 53.64e-3)):
        render_frame(ds, t, "speed", ax=ax, vmin=0.0, vmax=15.0)
    fig.tight_layout()
    fig.savefig(Path(outdir) / "die_cavity_dummy.png")
    plt.close(fig)


#: dam-break convergence (configs/convergence_dam_break.yaml without its `long` dx = 0.005 level)
CONV_METHODS = {"default": "configs/dam_break.yaml", "paper_method": "configs/dam_break_paper_method.yaml"}
CONV_DX = (0.04, 0.02, 0.01)
CONV_WINDOW = (1.0, 2.55)  # reference points judged on Z − Z0: T = 1 … 2.5 as tests/validation/test_dam_break.py


def travelled_error(ds, ref, a=1.0, g=9.81, window=CONV_WINDOW):
    """(Z − Z0) / (Z_ref − Z0) − 1 at the reference points with T inside ``window``
    (Z = x_front / a, Z0 = 1: the column's width; the run's front linear between frames)."""
    T = ds.time.values * math.sqrt(2 * g / a)
    Z = front_position(ds) / a
    r = ref[(ref[:, 0] >= window[0]) & (ref[:, 0] <= window[1])]
    return (np.interp(r[:, 0], T, Z) - 1.0) / (r[:, 1] - 1.0) - 1.0


def _fit_order(dx, err):
    ok = np.isfinite(err) & (np.asarray(err) > 0)
    return float(np.polyfit(np.log(np.asarray(dx)[ok]), np.log(np.asarray(err)[ok]), 1)[0])


def dam_break_convergence(outdir, tmp, study=None):
    """Dam break, default and the paper's method at dx = 0.04, 0.02, 0.01 to T = 3.5: front
    error on the travelled distance Z − Z0 against Martin & Moyce and Koshizuka & Oka (T = 1 …
    2.5), column-height RMS against Martin & Moyce, the front's difference between successive
    levels, against dx and against wall time (one numba thread). ``study``: the directory of
    ``sphkit ablate configs/convergence_dam_break.yaml`` (its run files and records are read,
    nothing is run; its dx = 0.005 level is added where both methods' runs are there); without
    it the six runs are made here (~5 min on one core, unloaded)."""
    from sphkit.analysis.case_metrics import DamBreakHeight

    import yaml

    Ts = math.sqrt(2 * 9.81 / 1.0)
    mm, ko = martin_moyce_front(), koshizuka_oka_front()
    # the study's own t_end and frame interval (T = 3.5, ΔT = 0.1), so a run here repeats its run
    study_set = yaml.safe_load((ROOT / "configs/convergence_dam_break.yaml").read_text())["variants"]["sets"][0]["set"]
    levels = CONV_DX
    if study is not None and all((Path(study) / "runs" / f"{m}+dx=0.005.nc").exists() for m in CONV_METHODS):
        levels = (*CONV_DX, 0.005)
    res, series = {}, {}
    for method, config in CONV_METHODS.items():
        for dx in levels:
            name = f"{method}+dx={dx:g}"
            ov = [f"case.dx={dx!r}", *(f"{k}={v!r}" for k, v in study_set.items()), "run.threads=1"]
            if study is None:
                cfg, ds, s = run(config, ov, tmp)
            else:
                cfg = load_config(ROOT / config, ov)
                ds = sphkit.open_run(Path(study) / "runs" / f"{name}.nc")
                s = json.loads((Path(study) / "records" / f"{name}.json").read_text())
            e_mm, e_ko = travelled_error(ds, mm), travelled_error(ds, ko)
            height = DamBreakHeight().compute(ds, cfg).scalars["height_error_martin_moyce"].value
            T = ds.time.values * Ts
            series[name] = (T, front_position(ds))
            res[name] = {
                "method": method, "dx": dx, "fluid_particles": int(s["fluid_particles"]), "steps": int(s["steps"]),
                "wall_s": float(s["wall_seconds"]),
                "mm_rms": float(np.sqrt(np.mean(e_mm ** 2))), "mm_max": float(np.max(np.abs(e_mm))),
                "mm_min": float(np.min(e_mm)), "mm_per_point": e_mm.round(4).tolist(),
                "ko_rms": float(np.sqrt(np.mean(e_ko ** 2))), "ko_max": float(np.max(np.abs(e_ko))),
                "height_rms": float(height),
                "T": T.round(3).tolist(), "Z": front_position(ds).round(4).tolist()}
    for method in CONV_METHODS:
        for c, f in zip(levels[:-1], levels[1:]):
            (T, Zc), (_, Zf) = series[f"{method}+dx={c:g}"], series[f"{method}+dx={f:g}"]
            w = (T >= CONV_WINDOW[0] - 1e-9) & (T <= CONV_WINDOW[1])  # the frame at T = 1 despite round-off
            res[f"{method}+dx={c:g}"]["front_diff_to_next"] = float(np.sqrt(np.mean((Zc[w] - Zf[w]) ** 2)))
    orders = {method: {k: _fit_order(levels, [res[f"{method}+dx={dx:g}"][k] for dx in levels])
                       for k in ("mm_rms", "mm_max", "ko_rms", "height_rms", "wall_s")}
              for method in CONV_METHODS}
    for method in CONV_METHODS:
        orders[method]["front_diff_to_next"] = _fit_order(
            levels[:-1], [res[f"{method}+dx={dx:g}"]["front_diff_to_next"] for dx in levels[:-1]])

    fig, axs = plt.subplots(1, 3, figsize=(15, 6.2))
    labels = {"default": "default (∇W/m + Fourtakas, dummy walls)", "paper_method": "paper's method (KGC + Shepard/30 + CDSBT)"}
    for method, colour in zip(CONV_METHODS, ("C0", "C1")):
        rows = [res[f"{method}+dx={dx:g}"] for dx in levels]
        dx = np.array(levels)
        wall = np.array([r["wall_s"] for r in rows])
        lab = labels[method]
        for key, style, what in (("mm_rms", "o-", "front Z − Z0 vs M&M, RMS"),
                                 ("mm_max", "o--", "front Z − Z0 vs M&M, max"),
                                 ("ko_rms", "^:", "front Z − Z0 vs K&O, RMS"),
                                 ("height_rms", "s-.", "column height vs M&M, RMS")):
            y = [r[key] for r in rows]
            axs[0].loglog(dx, y, style, color=colour, label=f"{what} ({orders[method][key]:+.2f})")
            if key in ("mm_rms", "height_rms"):
                axs[2].loglog(wall, y, style, color=colour, label=f"{lab}: {what}")
        axs[1].loglog(dx[:-1], [r["front_diff_to_next"] for r in rows[:-1]], "o-", color=colour,
                      label=f"{lab} ({orders[method]['front_diff_to_next']:+.2f})")
    xs = np.array([0.01, 0.04])
    axs[1].loglog(xs, 0.04 * (xs / 0.02), "k:", lw=1, label="∝ dx")
    axs[0].set_title("error against the experiments (fitted order)", fontsize=10)
    axs[0].set_ylabel("error [1]: relative on Z − Z0; height in units of 2a")
    axs[1].set_title("front: RMS |Z(dx) − Z(dx/2)|, T = 1 … 2.55", fontsize=10)
    axs[1].set_ylabel("difference [a]")
    axs[2].set_title("error against wall time (one numba thread)", fontsize=10)
    axs[2].set_xlabel("wall time of the stepping [s]")
    for ax in axs[:2]:
        ax.set_xlabel("dx [m]")
        ax.set_xticks(levels)
        ax.set_xticklabels([f"{d:g}" for d in levels])
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    for ax in axs:
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14))
    axs[0].text(0.02, 0.02, "blue: default; orange: paper's method", transform=axs[0].transAxes, fontsize=7)
    fig.suptitle("2-D dam break (column a × 2a, n² = 2): convergence to T = 3.5, errors on T = 1 … 2.5"
                 + ("" if study is None else f"; runs of the study {Path(study).name}"))
    fig.tight_layout()
    fig.savefig(outdir / "dam_break_convergence.png", dpi=110)
    (outdir / "dam_break_convergence.json").write_text(json.dumps({"runs": res, "orders": orders}, indent=1))


TG_DX = (0.04, 0.02, 0.01)
#: label → overrides of configs/taylor_green.yaml (which shifts)
TG_VARIANTS = {"Fickian shifting (shipped)": [], "no shifting": ["shifting.kind=none"]}


def taylor_green(outdir, tmp):
    """configs/taylor_green.yaml at three resolutions with and without shifting: the kinetic
    energy against e^{2bt} and the RMS velocity error against dx (fitted order)."""
    from sphkit.analysis.metrics import decay_rate, taylor_green_velocity_error

    res, series = {}, {}
    for label, extra in TG_VARIANTS.items():
        for dx in TG_DX:
            cfg, ds, summary = run("configs/taylor_green.yaml", [f"case.dx={dx}", "run.threads=1", *extra], tmp)
            case, nu = cfg.case, cfg.viscosity.nu
            t, ke = ds.time.values, ds.kinetic_energy.values
            exact = 2.0 * case.decay_rate(nu)
            res[f"{label}+dx={dx:g}"] = {
                "decay_rate_error": decay_rate(t, ke) / exact - 1.0,
                "velocity_L2_end": taylor_green_velocity_error(ds, t.size - 1, case, nu),
                "ke_ratio_end": float(ke[-1] / (ke[0] * math.exp(exact * t[-1]))),
                "wall_s": float(summary["wall_seconds"])}
            series[(label, dx)] = (t, ke / (ke[0] * np.exp(exact * t)))
    orders = {label: _fit_order(TG_DX, [res[f"{label}+dx={dx:g}"]["velocity_L2_end"] for dx in TG_DX])
              for label in TG_VARIANTS}
    fig, axs = plt.subplots(1, 2, figsize=(12, 4.8))
    for label, colour in zip(TG_VARIANTS, ("C0", "C3")):
        for dx, style in zip(TG_DX, (":", "--", "-")):
            t, ratio = series[(label, dx)]
            axs[0].semilogy(t, ratio, style, color=colour, label=f"{label}, {round(1 / dx)}²")
        y = [res[f"{label}+dx={dx:g}"]["velocity_L2_end"] for dx in TG_DX]
        axs[1].loglog(TG_DX, y, "o-", color=colour, label=f"{label} (order {orders[label]:+.2f})")
    axs[0].axhline(1.0, color="k", lw=0.8)
    axs[0].set_xlabel("t [s]")
    axs[0].set_ylabel("kinetic energy / exact e^{2bt}")
    axs[0].set_title("kinetic energy against the exact decay (Re = 100)", fontsize=10)
    axs[1].set_xlabel("dx [m]")
    axs[1].set_ylabel("RMS |v − v_exact| / (U e^{bt}) at t = 1 s")
    axs[1].set_title("velocity error against dx (fitted order)", fontsize=10)
    axs[1].set_xticks(TG_DX)
    axs[1].set_xticklabels([f"{d:g}" for d in TG_DX])
    axs[1].xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    for ax in axs:
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fig.suptitle("Taylor–Green vortex, periodic unit square: quintic spline h = dx, laminar ν = 0.01 m² s-1")
    fig.tight_layout()
    fig.savefig(outdir / "taylor_green.png", dpi=110)
    (outdir / "taylor_green.json").write_text(json.dumps({"runs": res, "orders": orders}, indent=1))


POIS_N = (20, 40, 80)
POIS_TIMES = (0.0225, 0.045, 0.1125, 0.225, 0.495)


def poiseuille(outdir, tmp):
    """configs/poiseuille.yaml at 20, 40 and 80 particles across the channel: profiles at
    Morris et al.'s times against the series (40 across), and the RMS error against dx."""
    from sphkit.analysis.metrics import poiseuille_velocity_error

    res, profiles = {}, {}
    for n in POIS_N:
        cfg, ds, summary = run("configs/poiseuille.yaml", [f"case.dx={1e-3 / n}", "run.threads=1"], tmp)
        case, nu = cfg.case, cfg.viscosity.nu
        row = {"wall_s": float(summary["wall_seconds"])}
        for when in POIS_TIMES:
            k = int(np.argmin(np.abs(ds.time.values - when)))
            row[f"rms_t{when:g}"], row[f"max_t{when:g}"] = poiseuille_velocity_error(ds, k, case, nu)
            if n == 40:
                fl = ds.tag.values == 0
                profiles[when] = (ds.position.values[k][fl, 1], ds.velocity.values[k][fl, 0], float(ds.time[k]))
        res[f"L/{n}"] = row
    scale = case.force * case.width ** 2 / (8 * nu)
    fig, axs = plt.subplots(1, 2, figsize=(12, 4.8))
    yy = np.linspace(0.0, case.width, 200)
    for when, colour in zip(POIS_TIMES, ("C0", "C1", "C2", "C3", "C4")):
        y, v, t = profiles[when]
        axs[0].plot(v / scale, y / case.width, ".", ms=2, color=colour)
        axs[0].plot(case.exact_velocity(yy, t, nu) / scale, yy / case.width, "-", lw=0.8, color=colour,
                    label=f"t = {t:.4g} s")
    axs[0].set_xlabel("v_x / (F L²/8ν)")
    axs[0].set_ylabel("y / L")
    axs[0].set_title("profiles, 40 particles across (dots) and the series (lines)", fontsize=10)
    dxs = [1e-3 / n for n in POIS_N]
    for when in (0.1125, 0.495):
        y = [res[f"L/{n}"][f"rms_t{when:g}"] for n in POIS_N]
        axs[1].loglog(dxs, y, "o-", label=f"t = {when:g} s (order {_fit_order(dxs, y):+.2f})")
    axs[1].set_xlabel("dx [m]")
    axs[1].set_ylabel("RMS |v_x − v_exact| / (F L²/8ν)")
    axs[1].set_title("error against dx (fitted order)", fontsize=10)
    for ax in axs:
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fig.suptitle("Poiseuille flow (Morris et al. 1997), periodic channel: quintic spline h = dx, Adami no-slip plates")
    fig.tight_layout()
    fig.savefig(outdir / "poiseuille.png", dpi=110)
    (outdir / "poiseuille.json").write_text(json.dumps(res, indent=1))


CASES = {"dam_break": dam_break, "hydrostatic": hydrostatic, "paper_method": paper_method,
         "dam_break_3d": dam_break_3d, "hydrostatic_3d": hydrostatic_3d, "die_cavity_dummy": die_cavity_dummy,
         "dam_break_convergence": dam_break_convergence, "taylor_green": taylor_green,
         "poiseuille": poiseuille}
DEFAULT = ("dam_break", "hydrostatic")  # paper_method and the 3-D cases are slow: ask with --only

if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", default=",".join(DEFAULT))
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent)
    ap.add_argument("--fine", action="store_true", help="also the dam break at dx = 0.01 (slow)")
    ap.add_argument("--paper-run", help="paper_method: an existing netCDF of dam_break_paper_method.yaml")
    ap.add_argument("--plain-run", help="paper_method: an existing netCDF of dam_break.yaml at dx = 0.01")
    ap.add_argument("--study", help="dam_break_convergence: the directory of sphkit ablate "
                                    "configs/convergence_dam_break.yaml (reuse its runs)")
    a = ap.parse_args()
    extra = {"dam_break": {"fine": a.fine},
             "paper_method": {"paper_run": a.paper_run, "plain_run": a.plain_run},
             "dam_break_convergence": {"study": a.study}}
    with tempfile.TemporaryDirectory() as tmp:
        for name in a.only.split(","):
            CASES[name](a.out, tmp, **extra.get(name, {}))
            print("wrote", name)
