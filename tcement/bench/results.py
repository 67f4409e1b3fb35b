"""``bench.json``: the rows of the sections run now replace their old rows, the others are kept;
then report.md and the plots are written from the merged data."""

from __future__ import annotations

import json
import os


def merge_and_write(out: str, new_rows: list, sections_run: list, summary: dict, notes: list, quick: bool,
                    mach: dict) -> dict:
    """Merge into ``out/bench.json`` (rows of the sections run now replace the old ones), then
    write report.md and the plots. Returns the data written."""
    from .report import write_plots, write_report

    os.makedirs(out, exist_ok=True)
    path = os.path.join(out, "bench.json")
    old = {}
    if os.path.exists(path):
        try:
            with open(path) as fh:
                old = json.load(fh)
        except (OSError, ValueError):
            old = {}
    rows = [r for r in old.get("rows", []) if r.get("section") not in sections_run] + list(new_rows)
    sec = dict(old.get("sections", {}))
    try:
        mach["loadavg_end"] = list(os.getloadavg())
    except OSError:
        pass
    for s in sections_run:
        sec[s] = {"date": mach["date"], "quick": bool(quick), "git": mach.get("git"), "notes": notes.get(s, [])}
    summ = dict(old.get("summary", {}))
    summ.update(summary)
    data = {"machine": mach, "sections": sec, "summary": summ, "rows": rows}
    with open(path, "w") as fh:
        json.dump(data, fh, indent=1, default=float)
    plots = write_plots(data, out)
    write_report(data, out, plots)
    print(f"wrote {path}, {os.path.join(out, 'report.md')}" + "".join(f", {p}" for p in plots), flush=True)
    return data

