"""``sphkit report DIR``: the Markdown report of a study directory (:mod:`sphkit.ablation`).

It writes ``report.md``, the PNG figures it links (``figures/``) and ``results.nc`` (the
:func:`sphkit.ablation.open_ablation` Dataset) into the output directory:

* a table per case of every variant: its coordinates, status, cost (wall time, threads,
  particle force evaluations per second) and metrics;
* error against wall time for every error metric of a case, the Pareto front (the variants no
  other variant beats on both) marked: the speed-against-error view;
* for a study that varies a ``*.dx`` key, each error metric against dx on log-log axes with the
  fitted order p of error ∝ dx^p for each group of the other coordinates;
* each metric's per-frame series, every variant of a case on one plot;
* snapshots of a case's variants side by side at common times.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

#: fractions of the common time range at which snapshots are drawn
SNAPSHOT_FRACTIONS = (1 / 3, 2 / 3, 1.0)
#: most variants drawn side by side in one snapshot figure
SNAPSHOT_MAX_VARIANTS = 8


def pareto_front(cost: np.ndarray, error: np.ndarray) -> np.ndarray:
    """Boolean mask of the points that no other point beats on both cost and error (lower is
    better on both; a point equal on one and lower on the other beats it). NaN points are
    never on the front."""
    cost, error = np.asarray(cost, float), np.asarray(error, float)
    ok = np.isfinite(cost) & np.isfinite(error)
    front = np.zeros(cost.shape, dtype=bool)
    for i in np.flatnonzero(ok):
        beaten = ok & (cost <= cost[i]) & (error <= error[i]) & ((cost < cost[i]) | (error < error[i]))
        front[i] = not beaten.any()
    return front


def fitted_order(dx: np.ndarray, error: np.ndarray) -> float:
    """Slope p of the least-squares line log(error) = p log(dx) + c over the points with
    finite positive values (nan with fewer than two distinct dx)."""
    dx, error = np.asarray(dx, float), np.asarray(error, float)
    ok = np.isfinite(dx) & np.isfinite(error) & (dx > 0) & (error > 0)
    if np.unique(dx[ok]).size < 2:
        return math.nan
    return float(np.polyfit(np.log(dx[ok]), np.log(error[ok]), 1)[0])


def _fmt(value) -> str:
    if isinstance(value, str):
        return value
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    v = float(value)
    if v == int(v) and abs(v) < 1e6:
        return str(int(v))
    return f"{v:.3g}"


def _metric_names(ds, case_mask, error_only: bool = False) -> list[str]:
    from sphkit.ablation import RECORD_FIELDS

    out = []
    for name, var in ds.data_vars.items():
        if name in RECORD_FIELDS or name in ("status", "error") or "error_metric" not in var.attrs:
            continue
        if error_only and not var.attrs["error_metric"]:
            continue
        if np.isfinite(var.values[case_mask].astype(float)).any():
            out.append(name)
    return out


def _coord_keys(ds) -> list[str]:
    return [c for c in ds.coords if c not in ("variant", "case")]


def _varying(ds, mask) -> list[str]:
    """The coordinates that take more than one value among the variants of ``mask``."""
    return [k for k in _coord_keys(ds) if len({str(v) for v in ds[k].values[mask]}) > 1]


def _dx_key(ds) -> str | None:
    keys = [k for k in _coord_keys(ds) if k.split(".")[-1] == "dx" and ds[k].dtype.kind == "f"]
    return keys[0] if keys else None


def _table(ds, mask) -> list[str]:
    keys = _varying(ds, mask) or _coord_keys(ds)
    metrics = _metric_names(ds, mask)
    cols = ["variant", *keys, "status", "t reached [s]", "wall [s]", "threads", "M evals/s", *metrics]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for i in np.flatnonzero(mask):
        row = [str(ds.variant.values[i]), *[_fmt(ds[k].values[i]) for k in keys], str(ds.status.values[i]),
               _fmt(ds.t_reached.values[i]), _fmt(ds.wall_seconds.values[i]), _fmt(ds.threads.values[i]),
               _fmt(ds.force_evaluations_per_second.values[i] / 1e6),
               *[_fmt(ds[m].values[i]) for m in metrics]]
        lines.append("| " + " | ".join(row) + " |")
    units = [f"{m}: {ds[m].attrs['long_name']} [{ds[m].attrs['units']}]" for m in metrics]
    if units:
        lines += ["", "Metrics: " + "; ".join(units) + "."]
    errors = [(str(ds.variant.values[i]), str(ds.error.values[i])) for i in np.flatnonzero(mask)
              if ds.status.values[i] != "ok" and ds.error.values[i]]
    if errors:
        lines += ["", "Stopped or failed:", ""] + [f"- `{n}`: {e}" for n, e in errors]
    return lines


def _figure(width=7.0, height=4.5):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=110)
    return fig, fig.add_subplot()


def _short(name: str, case_prefix: str) -> str:
    return name[len(case_prefix) + 1:] if case_prefix and name.startswith(case_prefix + "+") else name


def _speed_error(ds, mask, metric: str, path: Path, prefix: str) -> list[str]:
    idx = np.flatnonzero(mask & (ds.status.values == "ok"))
    cost, err = ds.wall_seconds.values[idx], ds[metric].values[idx].astype(float)
    front = pareto_front(cost, err)
    fig, ax = _figure()
    finite = np.isfinite(cost) & np.isfinite(err)
    ax.scatter(cost[finite & ~front], err[finite & ~front], c="tab:blue", s=28, label="variant")
    ax.scatter(cost[front], err[front], c="tab:red", s=40, label="Pareto front", zorder=3)
    order = np.argsort(cost[front])
    ax.step(cost[front][order], err[front][order], where="post", c="tab:red", lw=1, alpha=0.6)
    for k, i in enumerate(idx):
        if finite[k]:
            ax.annotate(_short(str(ds.variant.values[i]), prefix), (cost[k], err[k]), fontsize=6,
                        xytext=(3, 3), textcoords="offset points")
    ax.set_xscale("log")
    if np.all(err[finite] > 0) and finite.any() and err[finite].max() / max(err[finite].min(), 1e-300) > 20:
        ax.set_yscale("log")
    threads = sorted({int(t) for t in ds.threads.values[idx] if np.isfinite(t)})
    ax.set_xlabel(f"wall time of the stepping [s] ({', '.join(map(str, threads))} thread(s) per run)")
    ax.set_ylabel(f"{metric} [{ds[metric].attrs['units']}]")
    ax.set_title(f"{prefix or ds.attrs['study']}: {metric} against cost", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    names = [_short(str(ds.variant.values[i]), prefix) for k, i in enumerate(idx) if front[k]]
    return [f"![{metric} against wall time]({path.parent.name}/{path.name})", "",
            f"Pareto front ({metric} against wall time): {', '.join(f'`{n}`' for n in names) or '–'}.", ""]


def _convergence(ds, mask, dx_key: str, metric: str, path: Path, prefix: str) -> tuple[list[str], list[str]]:
    """Log-log plot of ``metric`` against dx per group of the other varying coordinates; the
    table rows of the fitted orders."""
    groups = _dx_groups(ds, mask, dx_key, np.flatnonzero(mask & (ds.status.values == "ok")))
    fig, ax = _figure()
    rows = []
    for label, members in groups.items():
        dx = ds[dx_key].values[members].astype(float)
        err = ds[metric].values[members].astype(float)
        order = np.argsort(dx)
        p = fitted_order(dx, err)
        ax.plot(dx[order], err[order], "o-", label=f"{label} (order {p:.2f})" if math.isfinite(p) else label)
        rows.append(f"| {metric} | {label} | " + "; ".join(f"{d:g}: {_fmt(e)}" for d, e in zip(dx[order], err[order]))
                    + f" | {_fmt(p)} |")
    _save_loglog(fig, ax, path, f"{dx_key} [m]", f"{metric} [{ds[metric].attrs['units']}]",
                 f"{prefix or ds.attrs['study']}: {metric} against dx")
    return [f"![{metric} against dx]({path.parent.name}/{path.name})", ""], rows


def _dx_groups(ds, mask, dx_key: str, idx) -> dict[str, list[int]]:
    """Variant indices ``idx`` grouped by the values of the varying coordinates other than dx."""
    others = [k for k in _varying(ds, mask) if k != dx_key]
    groups: dict[str, list[int]] = {}
    for i in idx:
        groups.setdefault(", ".join(f"{k}={ds[k].values[i]}" for k in others) or "all", []).append(i)
    return groups


def _save_loglog(fig, ax, path: Path, xlabel: str, ylabel: str, title: str) -> None:
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)


def series_difference(t_a: np.ndarray, y_a: np.ndarray, t_b: np.ndarray, y_b: np.ndarray) -> float:
    """RMS of y_a − y_b at the times t_a inside t_b's range (y_b linearly interpolated),
    over the finite values; nan if none."""
    ok_b = np.isfinite(y_b)
    if ok_b.sum() < 2:
        return math.nan
    tb, yb = t_b[ok_b], y_b[ok_b]
    sel = np.isfinite(y_a) & (t_a >= tb[0]) & (t_a <= tb[-1])
    if not sel.any():
        return math.nan
    d = y_a[sel] - np.interp(t_a[sel], tb, yb)
    return float(np.sqrt(np.mean(d * d)))


def _self_convergence(ds, mask, dx_key: str, series: dict, fig_dir: Path, prefix: str) -> tuple[list[str], list[str]]:
    """For each per-frame series: the RMS difference between the series at successive dx
    (each level against the next finer one) against the coarser dx, on log-log axes, with
    the fitted order; the table rows."""
    idx = [i for i in np.flatnonzero(mask & (ds.status.values == "ok")) if str(ds.variant.values[i]) in series]
    groups = _dx_groups(ds, mask, dx_key, idx)
    names: list[str] = []
    for i in idx:
        names += [m for m in series[str(ds.variant.values[i])].data_vars if m not in names]
    lines, rows = [], []
    for m in names:
        fig, ax = _figure()
        drawn = False
        for label, members in groups.items():
            members = sorted(members, key=lambda i: -float(ds[dx_key].values[i]))  # coarse → fine
            pts = []
            for a, b in zip(members, members[1:]):
                sa, sb = series[str(ds.variant.values[a])], series[str(ds.variant.values[b])]
                if m in sa and m in sb:
                    pts.append((float(ds[dx_key].values[a]), float(ds[dx_key].values[b]),
                                series_difference(sa.time.values, sa[m].values, sb.time.values, sb[m].values)))
            if len(pts) < 1:
                continue
            dxs = np.array([p[0] for p in pts])
            diffs = np.array([p[2] for p in pts])
            p = fitted_order(dxs, diffs)
            ax.plot(dxs, diffs, "o-", label=f"{label} (order {p:.2f})" if math.isfinite(p) else label)
            drawn = True
            rows.append(f"| {m} | {label} | " + "; ".join(f"{a:g} vs {b:g}: {_fmt(d)}" for a, b, d in pts)
                        + f" | {_fmt(p)} |")
        if drawn:
            path = fig_dir / f"{_slug(prefix)}selfconv_{m}.png"
            _save_loglog(fig, ax, path, f"{dx_key} of the coarser level [m]",
                         f"RMS difference of {m} to the next finer level",
                         f"{prefix or ds.attrs['study']}: self-convergence of {m}")
            lines += [f"![self-convergence of {m}]({fig_dir.name}/{path.name})", ""]
    return lines, rows


def _series_plots(ds, mask, series: dict, fig_dir: Path, prefix: str) -> list[str]:
    names = [str(ds.variant.values[i]) for i in np.flatnonzero(mask)]
    present = [n for n in names if n in series]
    metrics: list[str] = []
    for n in present:
        metrics += [m for m in series[n].data_vars if m not in metrics]
    lines = []
    for m in metrics:
        fig, ax = _figure()
        units = ""
        for n in present:
            if m in series[n]:
                s = series[n][m]
                units = s.attrs.get("units", "")
                ax.plot(series[n].time.values, s.values, lw=1, label=_short(n, prefix))
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"{m} [{units}]")
        ax.set_title(f"{prefix or ds.attrs['study']}: {m}", fontsize=9)
        ax.legend(fontsize=6, ncol=2)
        fig.tight_layout()
        path = fig_dir / f"{_slug(prefix)}series_{m}.png"
        fig.savefig(path)
        lines += [f"![{m} per frame]({fig_dir.name}/{path.name})", ""]
    return lines


def _slug(prefix: str) -> str:
    return f"{prefix}_" if prefix else ""


def _snapshots(out_dir: Path, ds, mask, field: str, fig_dir: Path, prefix: str) -> list[str]:
    """Variants side by side (columns) at :data:`SNAPSHOT_FRACTIONS` of the time range that
    every variant that ran to its end shares (rows); a variant stopped before a row's time
    gets a panel saying when it stopped. With ``field`` speed, a row shares one colour range,
    0 to the median of the variants' largest speeds at that time."""
    from matplotlib.figure import Figure

    from sphkit.ablation import open_ablation_runs
    from sphkit.io.plotting import render_frame

    idx = np.flatnonzero(mask)[:SNAPSHOT_MAX_VARIANTS]
    names = [str(ds.variant.values[i]) for i in idx]
    finished = {str(ds.variant.values[i]) for i in idx if ds.status.values[i] == "ok"}
    runs = open_ablation_runs(out_dir, names)
    try:
        if not runs:
            return []
        ends = {n: float(r.time.values[-1]) for n, r in runs.items()}
        t_common = min(ends[n] for n in (finished & set(runs) or set(runs)))
        times = [f * t_common for f in SNAPSHOT_FRACTIONS]
        ncol, nrow = len(runs), len(times)
        fig = Figure(figsize=(2.6 * ncol + 0.5, 2.3 * nrow + 0.4), dpi=100)
        for r, t in enumerate(times):
            reached = {n: run for n, run in runs.items() if ends[n] >= t * (1 - 1e-9)}
            vmax = None
            if field == "speed" and reached:
                vmax = float(np.median([run.max_speed.values[int(np.argmin(np.abs(run.time.values - t)))]
                                        for run in reached.values()])) or None
            for c, (name, run) in enumerate(runs.items()):
                ax = fig.add_subplot(nrow, ncol, r * ncol + c + 1)
                if name not in reached:
                    ax.text(0.5, 0.5, f"{_short(name, prefix)}\nstopped at\nt = {1e3 * ends[name]:.4g} ms",
                            ha="center", va="center", fontsize=7, transform=ax.transAxes)
                    ax.set_axis_off()
                    continue
                render_frame(run, time=t, field=field, ax=ax, vmin=0.0 if vmax else None, vmax=vmax)
                if ax.get_legend() is not None:
                    ax.get_legend().remove()
                ax.set_title(f"{_short(name, prefix)}\nt = {1e3 * t:.4g} ms", fontsize=6)
                ax.tick_params(labelsize=5)
                ax.xaxis.label.set_size(6)
                ax.yaxis.label.set_size(6)
                cbar = fig.axes[-1]
                if cbar is not ax:
                    cbar.tick_params(labelsize=5)
                    cbar.yaxis.label.set_size(5)
        fig.tight_layout()
        path = fig_dir / f"{_slug(prefix)}snapshots_{field}.png"
        fig.savefig(path)
    finally:
        for run in runs.values():
            run.close()
    shown = "" if len(names) == int(mask.sum()) else f" (the first {len(names)} variants)"
    scale = "; colour range per row: 0 to the median variant's largest speed" if field == "speed" else ""
    return [f"Snapshots ({field}) at t = {', '.join(f'{1e3 * t:.4g}' for t in times)} ms{shown}{scale}:", "",
            f"![snapshots]({fig_dir.name}/{path.name})", ""]


def write_report(study_dir: str | os.PathLike, out_dir: str | os.PathLike | None = None,
                 snapshot_field: str = "speed", snapshots: bool = True) -> Path:
    """Write ``report.md``, ``figures/*.png`` and ``results.nc`` of the study in ``study_dir``
    into ``out_dir`` (default: the study directory); return the report's path."""
    from sphkit.ablation import open_ablation, open_metric_series

    study_dir = Path(study_dir)
    out_dir = Path(out_dir) if out_dir is not None else study_dir
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    ds = open_ablation(study_dir)
    series = open_metric_series(study_dir)
    ds.to_netcdf(out_dir / "results.nc", engine="netcdf4")
    status = {s: int((ds.status.values == s).sum()) for s in dict.fromkeys(ds.status.values)}
    threads = sorted({int(t) for t in ds.threads.values if np.isfinite(t)})
    lines = [f"# Study `{ds.attrs['study']}`", "",
             f"Source: `{Path(ds.attrs['source']).name}`; {ds.sizes['variant']} variants "
             f"({', '.join(f'{n} {s}' for s, n in status.items())}); numba threads per run: "
             f"{', '.join(map(str, threads)) or '–'}. Wall time is the stepping (start-up, i.e. scene "
             "building and compilation or cache loading, excluded); every run on the machine of the study.",
             "", f"Reproduce: `sphkit ablate {Path(ds.attrs['source']).name} --out DIR && sphkit report DIR`; "
             "results: `sphkit.open_ablation(DIR)` (also `results.nc` here).", ""]
    cases = list(dict.fromkeys(ds.case.values))
    dx_key = _dx_key(ds)
    order_rows: list[str] = []
    self_rows: list[str] = []
    for case in cases:
        mask = ds.case.values == case
        sets = list(dict.fromkeys(ds["set"].values[mask])) if "set" in ds.coords else []
        prefix = sets[0] if len(sets) == 1 else ""
        lines += [f"## {prefix or case}" + (f" (`{case}`)" if prefix else ""), ""]
        lines += _table(ds, mask) + [""]
        errors = _metric_names(ds, mask, error_only=True)
        if errors:
            lines += ["### Error against cost", ""]
        for m in errors:
            lines += _speed_error(ds, mask, m, fig_dir / f"{_slug(prefix or case)}cost_{m}.png", prefix)
        if dx_key and len(_varying(ds, mask)) and dx_key in _varying(ds, mask):
            lines += ["### Convergence", ""]
            for m in errors + ["wall_seconds"]:
                if m == "wall_seconds":
                    ds[m].attrs.setdefault("units", "s")
                plot, rows = _convergence(ds, mask, dx_key, m, fig_dir / f"{_slug(prefix or case)}dx_{m}.png", prefix)
                lines += plot
                order_rows += rows
            plots, rows = _self_convergence(ds, mask, dx_key, series, fig_dir, prefix or case)
            if plots:
                lines += ["Self-convergence: each per-frame series against the next finer level's "
                          "(RMS difference over the frames both have):", ""] + plots
                self_rows += rows
        series_lines = _series_plots(ds, mask, series, fig_dir, prefix or case)
        if series_lines:
            lines += ["### Per-frame series", ""] + series_lines
        if snapshots:
            lines += _snapshots(study_dir, ds, mask, snapshot_field, fig_dir, prefix or case)
    if order_rows:
        lines += ["## Fitted orders (error ∝ dx^p)", "", "| metric | group | dx: value | p |", "|---|---|---|---|",
                  *order_rows, ""]
    if self_rows:
        lines += ["## Self-convergence (difference to the next finer level ∝ dx^p)", "",
                  "| series | group | levels: RMS difference | p |", "|---|---|---|---|", *self_rows, ""]
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path
