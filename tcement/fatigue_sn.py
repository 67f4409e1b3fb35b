"""The S-N curve of the engine's cement fatigue, measured the way a fatigue test rig does it.

One cement link per load fraction joins a fixed mass to a driven one (:meth:`SceneBuilder.drive`);
the driven mass cycles the link from rest to its load fraction ``f`` (a sinusoid of the
distance between ``d0`` and ``d0 + f (d_peak - d0)``) until it breaks. The cycles it lasted,
against the law's ``N(f) = ((f - e)/(1 - e))^(-m)`` of :mod:`tcement.fatigue`, is the S-N curve;
``python -m tcement.fatigue_sn`` draws it to ``renders/fatigue_sn.png``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

#: Rest length (m), peak ratio and cycling frequency (Hz) of the test links.
D0 = 0.01
PEAK = 1.02
FREQUENCY = 10.0


def sn_experiment(fatigue, fractions, steps_per_cycle: int = 100, max_cycles: int | None = None,
                  precision: str = "f32") -> np.ndarray:
    """Cycles each link lasted (float, np.inf when it was still whole after ``max_cycles``), one
    link per load fraction in ``fractions``, all in one scene. The count is the number of peaks
    the link went through before it broke (its ``ceil(N)``-th peak breaks it under the law).
    ``max_cycles`` default: 1.5 x the law's largest finite N, plus 3."""
    import tcement as tc

    fr = np.asarray(fractions, dtype=np.float64).reshape(-1)
    law = fatigue.cycles_to_failure(fr)
    if max_cycles is None:
        finite = law[np.isfinite(law)]
        max_cycles = int(math.ceil(1.5 * finite.max())) + 3 if finite.size else 100
    b = tc.SceneBuilder(gravity=(0.0, 0.0, 0.0))
    cement = tc.Cement(stiffness=1000.0, peak_ratio=PEAK, break_ratio=PEAK + 0.01, free_ratio=PEAK + 0.04,
                       fatigue=fatigue)
    links = []
    for k, f in enumerate(fr):
        amp = 0.5 * f * (PEAK - 1.0) * D0
        a = b.add_mass((0.0, 0.1 * k, 0.0), 1.0, fixed=True)
        c = b.add_mass((D0 + amp, 0.1 * k, 0.0), 1.0)
        links.append(int(b.add_links([[a, c]], cement, rest_lengths=[D0])[0]))
        # d = d0 + amp (1 + sin): from rest, up to f at t = (k - 3/4) / FREQUENCY, k = 1, 2, ...
        b.drive([c], tc.Sinusoid(amplitude=(amp, 0.0, 0.0), frequency=FREQUENCY))
    sim = b.finalize(dt=1.0 / (FREQUENCY * steps_per_cycle), precision=precision, execution="serial", threads=1)
    try:
        sim.step(int(max_cycles * steps_per_cycle))
        at = {r["link"]: r["t"] for r in sim.break_log()}
    finally:
        sim.close()
    return np.array([math.floor(at[l] * FREQUENCY + 0.75) if l in at else np.inf for l in links], dtype=np.float64)


def plot_sn(fatigue, fractions, measured, path, runout: float | None = None) -> Path:
    """The measured cycles to failure against the law (log cycles across, load fraction up);
    links still whole are drawn at ``runout`` (the cycles they were run)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fr = np.asarray(fractions, dtype=np.float64)
    meas = np.asarray(measured, dtype=np.float64)
    e, m = fatigue.endurance, fatigue.exponent
    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=120)
    fig.subplots_adjust(left=0.12, right=0.97, bottom=0.13, top=0.92)
    ok = np.isfinite(meas)
    top = max(float(runout or 0.0), float(meas[ok].max()) if ok.any() else 1.0, 10.0)
    ff = np.linspace(e + 1e-4, 1.0, 2000)
    ax.plot(fatigue.cycles_to_failure(ff), ff, color="0.3", lw=1.5,
            label=f"law N = ((f - e)/(1 - e))^-m, m = {m:g}, e = {e:g}")
    ax.axhline(e, color="0.3", lw=1.0, ls=":", label="endurance: no damage at or under it")
    ax.plot(meas[ok], fr[ok], "o", color="tab:red", ms=6, label="engine: cycles to the break")
    if (~ok).any():
        ax.plot(np.full((~ok).sum(), top), fr[~ok], ">", color="tab:blue", ms=7,
                label=f"engine: still whole after {top:.0f} cycles")
    ax.set_xscale("log")
    ax.set_xlim(0.7, top * 3)
    ax.set_title(f"cement fatigue, S-N: the engine against the law ({len(fr)} links)", fontsize=10)
    ax.set_xlabel("cycles from rest to the load fraction f")
    ax.set_ylabel("load fraction f (tension / peak cohesion)")
    ax.set_ylim(0.0, 1.05)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    import argparse

    import tcement as tc

    p = argparse.ArgumentParser(prog="python -m tcement.fatigue_sn",
                                description="Measure the engine's S-N curve of cement fatigue and plot it "
                                            "against the law.")
    p.add_argument("--out", default="renders/fatigue_sn.png", help="the plot (PNG; default %(default)s)")
    p.add_argument("--exponent", type=float, default=4.0, help="m (default %(default)s)")
    p.add_argument("--endurance", type=float, default=0.25, help="e (default %(default)s)")
    p.add_argument("--precision", choices=("f32", "f64"), default="f64",
                   help="the engine's precision (default %(default)s: in f32 a link's length rounds to about "
                        "5e-6 of its load fraction, which moves N by a few tens near the endurance, where "
                        "N grows fastest)")
    a = p.parse_args(argv)
    try:
        law = tc.Fatigue(exponent=a.exponent, endurance=a.endurance)
    except ValueError as e:
        p.error(str(e))
    runout = 100_000
    fr = np.array([0.15, 0.2, 0.24, 0.3, 0.35, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.97])
    fr = fr[(fr <= law.endurance) | (law.cycles_to_failure(fr) < runout)]
    meas = sn_experiment(law, fr, steps_per_cycle=20, max_cycles=runout, precision=a.precision)
    out = plot_sn(law, fr, meas, a.out, runout=runout)
    for f, n_law, n in zip(fr, law.cycles_to_failure(fr), meas):
        print(f"f = {f:.2f}: law N = {n_law:.4g}, engine {n:.0f} cycles")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
