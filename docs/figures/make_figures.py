"""Regenerate the validation figures of docs/validation.md (needs matplotlib: pip install -e .[plot]).

    python docs/figures/make_figures.py [--only dam_break,hydrostatic] [--out docs/figures]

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
import numpy as np  # noqa: E402

import sphkit  # noqa: E402
from sphkit.analysis.metrics import front_position, hydrostatic_errors  # noqa: E402
from sphkit.analysis.references import koshizuka_oka_front, martin_moyce_front  # noqa: E402
from sphkit.config import load_config  # noqa: E402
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
    axs[1].legend(fontsize=8)
    axs[1].grid(alpha=0.3)
    fig.suptitle(f"Hydrostatic tank, {cfg.kernel.kind} h = {cfg.kernel.h_factor} dx, {cfg.boundary.kind} walls")
    fig.tight_layout()
    fig.savefig(outdir / "hydrostatic_tank.png", dpi=120)
    (outdir / "hydrostatic_tank.json").write_text(json.dumps({"final": errs[-1], "wall_s": summary["wall_seconds"]}, indent=1))


CASES = {"dam_break": dam_break, "hydrostatic": hydrostatic}

if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", default=",".join(CASES))
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent)
    ap.add_argument("--fine", action="store_true", help="also the dam break at dx = 0.01 (slow)")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for name in a.only.split(","):
            CASES[name](a.out, tmp, **({"fine": a.fine} if name == "dam_break" else {}))
            print("wrote", name)
