"""The sweep's two pictures (matplotlib, Agg).

* ``phase.png``: the outcome class over the first two varied keys, one marker per cell (its
  final fragment count written beside it; a cross for a cell that failed, timed out or was lost),
  over regions coloured by the nearest cell's class (distances in the axes' own scale: log for
  log ranges); the sweep's ``marks`` as labelled stars. One varied key: final fragments against it.
* ``contact_sheet.png``: the cells' final stills in a grid (the second key's values down, the
  first's across, for a grid sweep), each labelled with its values and outcome.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = ["phase", "contact_sheet", "CLASS_COLORS"]

CLASS_COLORS = {"resists": "#3b6fb6", "breaks_in_two": "#59a89c", "breaks_in_three": "#f0a030",
                "shatters": "#d43d35", "none": "#999999"}
_LABELS = {"resists": "resists (1 fragment)", "breaks_in_two": "2 fragments",
           "breaks_in_three": "breaks in three (3)", "shatters": "shatters (> 3)", "none": "no fragment"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _numeric(vals) -> bool:
    return all(isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) for v in vals)


def _axis(df, key, spec):
    """(positions, log scale?, tick labels or None) of a key's column."""
    vals = list(df[key])
    if _numeric(vals):
        x = np.asarray(vals, dtype=float)
        pos = x[x > 0]
        log = key in spec.log_keys() or (len(pos) == len(x) and len(x) and x.max() / x.min() >= 20)
        return x, bool(log), None
    cats = list(dict.fromkeys(map(str, vals)))
    return np.array([cats.index(str(v)) for v in vals], dtype=float), False, cats


def _label(key, v) -> str:
    if isinstance(v, float):
        return f"{key.split('.')[-1]}={v:.4g}"
    return f"{key.split('.')[-1]}={v}"


def _scales(ax, logx=False, logy=False, catx=None, caty=None) -> None:
    """Log scales and category ticks of the axes, as :func:`_axis` found them."""
    if logx:
        ax.set_xscale("log")
    if logy:
        ax.set_yscale("log")
    if catx:
        ax.set_xticks(range(len(catx)), catx)
    if caty:
        ax.set_yticks(range(len(caty)), caty)


def _marks(ax, spec, kx, ky) -> None:
    """The sweep's ``marks`` that give both keys, as labelled stars."""
    for label, pt in (spec.marks or {}).items():
        if kx in pt and ky in pt:
            ax.scatter(pt[kx], pt[ky], marker="*", s=520, facecolor="none", edgecolor="k", linewidth=1.3, zorder=5)
            ax.annotate(label, (pt[kx], pt[ky]), textcoords="offset points", xytext=(9, -12), fontsize=8,
                        fontweight="bold", zorder=6,
                        bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="0.5", alpha=0.85))


def _save(fig, path: Path) -> None:
    tmp = path.with_name(f".{path.stem}.tmp.png")
    fig.savefig(tmp, dpi=110)
    tmp.replace(path)


def phase(df, spec, out) -> Path | None:
    """The phase diagram; None (and no file) when no cell has a row yet."""
    if not len(df):
        return None
    plt = _plt()
    out = Path(out)
    path = out / "phase.png"
    keys = [a.key for a in spec.axes] or spec.keys
    fig, ax = plt.subplots(figsize=(7.5, 5.8))
    ok = df["status"] == "ok"
    cls = [c if isinstance(c, str) else None for c in df["outcome"]]
    if len(keys) == 1:
        k = keys[0]
        x, log, cats = _axis(df, k, spec)
        y = np.asarray([v if v is not None and v == v else np.nan for v in df["fragments_final"]], dtype=float)
        order = np.argsort(x, kind="stable")
        ax.plot(x[order][ok.values[order]], y[order][ok.values[order]], "-", color="0.6", zorder=1)
        for i in range(len(df)):
            if ok.iloc[i]:
                ax.scatter(x[i], y[i], s=60, color=CLASS_COLORS.get(cls[i], "k"), edgecolor="k", zorder=3)
            else:
                ax.scatter(x[i], 0, marker="x", s=60, color="k", zorder=3)
        _scales(ax, log, False, cats)
        ax.set_xlabel(k)
        ax.set_ylabel("fragments at the end")
    else:
        kx, ky = keys[0], keys[1]
        x, logx, catx = _axis(df, kx, spec)
        y, logy, caty = _axis(df, ky, spec)
        tx = (lambda v: np.log10(v)) if logx else (lambda v: v)
        ty = (lambda v: np.log10(v)) if logy else (lambda v: v)
        good = ok.values & np.array([c is not None for c in cls])
        if good.any() and len(x):
            X, Y = tx(x), ty(y)
            xl, xh = X.min(), X.max()
            yl, yh = Y.min(), Y.max()
            px = (xh - xl) * 0.08 or 0.5
            py = (yh - yl) * 0.08 or 0.5
            ex = np.linspace(xl - px, xh + px, 241)  # cell edges, in the axes' own scale
            ey = np.linspace(yl - py, yh + py, 241)
            gx, gy = 0.5 * (ex[1:] + ex[:-1]), 0.5 * (ey[1:] + ey[:-1])
            GX, GY = np.meshgrid(gx, gy)
            sx, sy = (xh - xl) or 1.0, (yh - yl) or 1.0
            d = ((GX[..., None] - X[good]) / sx) ** 2 + ((GY[..., None] - Y[good]) / sy) ** 2
            near = np.argmin(d, axis=-1)
            names = list(CLASS_COLORS)
            gcls = np.array([names.index(c) for c in np.array(cls, dtype=object)[good]])
            img = gcls[near]
            from matplotlib.colors import ListedColormap

            cmap = ListedColormap([CLASS_COLORS[n] for n in names])
            # pcolormesh (not imshow): its cells follow a log axis
            ax.pcolormesh(10 ** ex if logx else ex, 10 ** ey if logy else ey, img, cmap=cmap, vmin=-0.5,
                          vmax=len(names) - 0.5, alpha=0.35, shading="flat", zorder=0, rasterized=True)
        for i in range(len(df)):
            if ok.iloc[i] and cls[i] is not None:
                ax.scatter(x[i], y[i], s=70, color=CLASS_COLORS[cls[i]], edgecolor="k", zorder=3)
                ax.annotate(str(df["fragments_final"].iloc[i]), (x[i], y[i]), textcoords="offset points",
                            xytext=(6, 5), fontsize=8, zorder=4)
            else:
                ax.scatter(x[i], y[i], marker="x", s=70, color="k", zorder=3)
                ax.annotate(str(df["status"].iloc[i]), (x[i], y[i]), textcoords="offset points", xytext=(6, 5),
                            fontsize=7, zorder=4)
        _marks(ax, spec, kx, ky)
        _scales(ax, logx, logy, catx, caty)
        ax.set_xlabel(kx)
        ax.set_ylabel(ky)
    from matplotlib.lines import Line2D

    present = [c for c in CLASS_COLORS if c in set(cls)]
    handles = [Line2D([], [], marker="o", ls="", markersize=8, markerfacecolor=CLASS_COLORS[c], markeredgecolor="k",
                      label=_LABELS[c]) for c in present]
    if (~ok).any():
        handles.append(Line2D([], [], marker="x", ls="", color="k", label="failed / timeout / lost"))
    if handles:
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=min(3, len(handles)),
                  fontsize=8, frameon=False)
    ax.set_title(f"{spec.name}: outcome of {len(df)} cells", fontsize=10)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return path


def _still(out: Path, cell: str):
    stills = sorted((out / "cells" / cell).glob("still_*.png"))
    if not stills:
        return None
    import imageio.v3 as iio

    return iio.imread(stills[-1])


def contact_sheet(df, spec, out) -> Path | None:
    """The final stills in a grid; None (and no file) when no cell has a still."""
    plt = _plt()
    out = Path(out)
    path = out / "contact_sheet.png"
    cells = list(df["cell"])
    if not any(next((out / "cells" / c).glob("still_*.png"), None) for c in cells):
        return None
    keys = [a.key for a in spec.axes] or spec.keys
    layout = {}
    if spec.mode == "grid" and len(keys) >= 2:
        from .results import _cell_value

        xs = list(dict.fromkeys(_cell_value(v) for v in spec.axes[0].values))
        ys = list(dict.fromkeys(_cell_value(v) for v in spec.axes[1].values))
        ncols, nrows = len(xs), len(ys)
        for i, c in enumerate(cells):
            vx, vy = df[keys[0]].iloc[i], df[keys[1]].iloc[i]
            try:
                pos = (nrows - 1 - ys.index(vy), xs.index(vx))
            except ValueError:
                continue
            layout.setdefault(pos, i)
        if len(layout) < len(cells):  # more than two keys or seeds: one panel per cell instead
            layout = {}
    if not layout:
        n = len(cells)
        ncols = max(1, math.ceil(math.sqrt(n)))
        nrows = math.ceil(n / ncols)
        layout = {(i // ncols, i % ncols): i for i in range(n)}
    first = next((_still(out, cells[i]) for i in layout.values() if _still(out, cells[i]) is not None), None)
    h, w = first.shape[:2]
    pw = 2.6
    ph = pw * h / w + 0.45
    fig, axes = plt.subplots(nrows, ncols, figsize=(pw * ncols, ph * nrows), squeeze=False)
    for a in axes.ravel():
        a.axis("off")
    for (r, cidx), i in layout.items():
        a = axes[r][cidx]
        img = _still(out, cells[i])
        row = df.iloc[i]
        if img is not None:
            a.imshow(img)
        else:
            a.text(0.5, 0.5, str(row["status"]), ha="center", va="center", transform=a.transAxes)
        vals = ", ".join(_label(k, row[k]) for k in keys)
        tag = row["outcome"] if isinstance(row["outcome"], str) else row["status"]
        color = CLASS_COLORS.get(tag, "k")
        a.set_title(f"{vals}\n{tag} ({row['fragments_final'] if row['status'] == 'ok' else '-'})", fontsize=7,
                    color=color)
    fig.suptitle(f"{spec.name}: final state of each cell", fontsize=10)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return path
