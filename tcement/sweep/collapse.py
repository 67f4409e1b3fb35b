"""``collapse.png``: the map of the time to collapse of a sweep (matplotlib, Agg).

Time to collapse is the results table's ``t_collapse``: the first frame (s after the release)
at which the object is in more than one fragment. Over the first two varied keys, each cell is
a tile coloured by its time to collapse (a grid sweep: the tiles of the grid; otherwise a
marker per cell), labelled with it; a cell that stayed whole to the end is drawn as "stands"
(light blue), a cell that failed as a cross; the sweep's ``marks`` are labelled stars. One
varied key: the time to collapse against it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .plots import _axis, _marks, _plt, _save, _scales

__all__ = ["collapse_map"]


def _times(df):
    t = np.asarray(df["t_collapse"], dtype=float)
    ok = (df["status"] == "ok").values
    return t, ok


def collapse_map(df, spec, out) -> Path | None:
    """Draw ``collapse.png`` into ``out``; None (and no file) when no cell has a row yet."""
    if not len(df) or "t_collapse" not in df:
        return None
    plt = _plt()
    from matplotlib import colormaps
    from matplotlib.colors import Normalize

    path = Path(out) / "collapse.png"
    keys = [a.key for a in spec.axes] or spec.keys
    t, ok = _times(df)
    broke = ok & np.isfinite(t)
    stood = ok & ~np.isfinite(t)
    cmap = colormaps["magma_r"]
    hi = float(np.nanmax(t[broke])) if broke.any() else 1.0
    norm = Normalize(vmin=0.0, vmax=max(hi, 1e-9))
    fig, ax = plt.subplots(figsize=(7.5, 5.8))
    if len(keys) == 1:
        k = keys[0]
        x, log, cats = _axis(df, k, spec)
        order = np.argsort(x, kind="stable")
        sel = order[broke[order]]
        ax.plot(x[sel], t[sel], "-o", color="0.3", zorder=2)
        if stood.any():
            ax.scatter(x[stood], np.full(stood.sum(), hi), marker="^", s=70, color="tab:blue", zorder=3,
                       label="stands to the end")
            ax.legend(fontsize=8)
        _scales(ax, log, False, cats)
        ax.set_xlabel(k)
        ax.set_ylabel("time to collapse, s after the release")
    else:
        kx, ky = keys[0], keys[1]
        x, logx, catx = _axis(df, kx, spec)
        y, logy, caty = _axis(df, ky, spec)
        ux, uy = np.unique(x), np.unique(y)
        grid = spec.mode == "grid" and len(ux) * len(uy) == len(df) and len(ux) > 1 and len(uy) > 1

        def edges(u, log):
            v = np.log10(u) if log else u
            mid = 0.5 * (v[1:] + v[:-1])
            e = np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])
            return 10 ** e if log else e

        if grid:
            img = np.full((len(uy), len(ux)), np.nan)
            mask = np.zeros_like(img, dtype=bool)
            for i in range(len(df)):
                r, c = int(np.searchsorted(uy, y[i])), int(np.searchsorted(ux, x[i]))
                if broke[i]:
                    img[r, c] = t[i]
                mask[r, c] = stood[i]
            ex, ey = edges(ux, logx), edges(uy, logy)
            ax.pcolormesh(ex, ey, np.ma.masked_invalid(img), cmap=cmap, norm=norm, shading="flat", zorder=0)
            ax.pcolormesh(ex, ey, np.ma.masked_where(~mask, np.ones_like(img)), cmap="Blues", vmin=0, vmax=4,
                          shading="flat", zorder=0)
        else:
            ax.scatter(x[broke], y[broke], c=t[broke], cmap=cmap, norm=norm, s=260, marker="s", edgecolor="k",
                       zorder=2)
            ax.scatter(x[stood], y[stood], s=260, marker="s", facecolor="#cfe0f3", edgecolor="k",
                       zorder=2)
        for i in range(len(df)):
            if broke[i]:
                label, colour = f"{t[i]:.2f} s", ("white" if norm(t[i]) > 0.45 else "black")
            elif stood[i]:
                label, colour = "stands", "black"
            else:
                label, colour = str(df["status"].iloc[i]), "black"
                ax.scatter(x[i], y[i], marker="x", s=70, color="k", zorder=3)
            ax.annotate(label, (x[i], y[i]), ha="center", va="center", fontsize=8, color=colour, zorder=4)
        _marks(ax, spec, kx, ky)
        _scales(ax, logx, logy, catx, caty)
        ax.set_xlabel(kx)
        ax.set_ylabel(ky)
        sm = plt.cm.ScalarMappable(norm=norm, cmap=cmap)
        fig.colorbar(sm, ax=ax, label="time to collapse (more than one fragment), s after the release")
    ax.set_title(f"{spec.name}: time to collapse of {len(df)} cells ({int(stood.sum())} stand)", fontsize=10)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return path
