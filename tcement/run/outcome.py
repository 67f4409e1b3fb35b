"""Per-frame measures of a running simulation and the outcome measures of summary.json
(listed in the package docstring): :class:`Tracker`."""

from __future__ import annotations

import math

import numpy as np

from .measures import METRIC_COLUMNS  # noqa: F401  (re-exported: the columns, declared in measures.py)

#: Speed (m/s) below which a fragment counts as at rest.
REST_SPEED = 0.01
#: "Right after the impact" (s): fragments are counted this long after the bob first touches.
IMPACT_WINDOW = 0.1


def _yaw_deg(ref: np.ndarray, cur: np.ndarray) -> float:
    """Best-fit rotation about z (degrees) taking the xy points ``ref`` to ``cur``."""
    p = ref[:, :2] - ref[:, :2].mean(0)
    q = cur[:, :2] - cur[:, :2].mean(0)
    s = float(np.sum(p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]))
    c = float(np.sum(p[:, 0] * q[:, 0] + p[:, 1] * q[:, 1]))
    return math.degrees(math.atan2(s, c))


class Tracker:
    """Per-frame measures of a running simulation (numpy only; nothing here steps physics)."""

    def __init__(self, sim, rest_speed: float = REST_SPEED, impact_window: float = IMPACT_WINDOW):
        self.sim = sim
        self.impact_window = float(impact_window)
        info = getattr(sim, "scene", None)
        self.info = info
        m = sim.model.np
        self.atom = np.asarray(m["atom"], dtype=np.int64)
        self.fixed = np.asarray(m["fixed"], dtype=bool)
        self.cement = np.asarray(sim.cement_mask(), dtype=bool)  # the links whose damage metrics.csv sums up
        sup = sim.support_atoms()
        self.atoms = np.array(sorted(set(np.unique(self.atom).tolist()) - set(sup)), dtype=np.int64)
        self.atom_index = {int(a): k for k, a in enumerate(self.atoms)}
        self.mobile_mask = np.isin(self.atom, self.atoms)
        # the masses of self.atoms, atom after atom (a stable sort keeps each atom's in index order),
        # and where each atom's run starts: per-atom reductions in one numpy call each
        self._by_atom = np.nonzero(self.mobile_mask)[0]
        self._by_atom = self._by_atom[np.argsort(self.atom[self._by_atom], kind="stable")]
        counts = np.searchsorted(self.atom[self._by_atom], self.atoms, side="right")
        self._atom_starts = np.concatenate([[0], counts[:-1]]).astype(np.int64)
        self._cement = sim.cement_mask()
        self._topology = None  # (intact cement, fragments, attached, labels, main): redone after a break
        self.rest_speed = float(rest_speed)
        self.t0 = sim.time
        self.x0 = sim.positions()
        g = sim.builder.ground
        self.ground_h = None if g is None else g.height
        r = info.contact_radius if info is not None else 0.0
        if g is not None:
            self.ground_r = (g.radius if g.radius is not None else r)
        else:
            self.ground_r = 0.0
        self.ground_tol = max(0.25 * r, 1e-4)
        self.bob = info.bob if info is not None else None
        self.bob_reach = (info.bob_radius + r) if info is not None else 0.0
        self.found = np.asarray(info.foundation_atoms if info is not None else [], dtype=np.int64)
        self.found_masses = np.nonzero(np.isin(self.atom, self.found))[0]
        self.t_impact = None
        # per frame, per atom: fragment label, grounded (fragment touches ground), max speed
        self.times: list[float] = []
        self.labels: list[np.ndarray] = []
        self.grounded: list[np.ndarray] = []
        self.own_grounded: list[np.ndarray] = []
        self.speed: list[np.ndarray] = []
        self.attached: list[np.ndarray] = []
        self.last = {}

    # per-frame series kept for the outcomes, and how a checkpoint stores them
    _SERIES = (("labels", np.int64), ("grounded", bool), ("own_grounded", bool), ("speed", np.float64),
               ("attached", bool))

    def get_state(self) -> tuple[dict, dict]:
        """(arrays, plain data) holding everything measured so far, for a checkpoint."""
        na = len(self.atoms)
        arrays = {"times": np.asarray(self.times, np.float64)}
        for name, dt in self._SERIES:
            seq = getattr(self, name)
            arrays[name] = np.asarray(seq, dtype=dt).reshape(len(seq), na)
        last = self.last
        data = {"t_impact": self.t_impact,
                "last": {"frags": [[int(a) for a in g] for g in last.get("frags", [])],
                         "att": sorted(int(a) for a in last.get("att", ())),
                         "main": [int(a) for a in last.get("main", [])]}}
        return arrays, data

    def set_state(self, arrays: dict, data: dict) -> None:
        self.times = [float(t) for t in arrays["times"]]
        for name, dt in self._SERIES:
            setattr(self, name, [np.asarray(r, dtype=dt) for r in arrays[name]])
        self.t_impact = data["t_impact"]
        last = data["last"]
        self.last = {"frags": [list(g) for g in last["frags"]], "att": set(last["att"]), "main": list(last["main"])}

    def bob_touches(self, x) -> bool:
        if self.bob is None or not self.mobile_mask.any():
            return False
        return bool(np.linalg.norm(x[self.mobile_mask] - x[self.bob], axis=1).min() < self.bob_reach)

    def advance(self, nsteps: int, probe_every: float = 1e-3) -> None:
        """Step ``nsteps``; until the bob first touches an atom, watch for it: when the bob is one
        of the solver's big contact masses its first contact step comes from the device (exact to
        the step); otherwise positions are probed every ``probe_every`` seconds of simulated time
        so ``t_impact`` is known finer than a frame."""
        sim = self.sim
        if self.bob is None or self.t_impact is not None:
            sim.step(nsteps)
            return
        watched = getattr(sim, "is_big_contact_mass", None)
        if watched is not None and watched(self.bob):
            # the solver records the bob's first contact step on the device: no probing
            sim.step(nsteps)
            first = sim.first_big_contact_step()
            if first is not None and first * sim.dt >= self.t0:
                self.t_impact = first * sim.dt - self.t0
            return
        chunk = max(1, int(round(probe_every / sim.dt)))
        fused = int(getattr(getattr(sim, "solver", None), "fused", 1) or 1)
        chunk = max(fused, fused * int(round(chunk / fused)))  # whole fused launches
        done = 0
        while done < nsteps:
            k = min(chunk, nsteps - done)
            sim.step(k)
            done += k
            if self.t_impact is None and self.bob_touches(sim.positions()):
                self.t_impact = sim.time - self.t0
                sim.step(nsteps - done)
                return

    def _fragments(self) -> tuple:
        """(fragments, attached atoms, fragment label per atom, main fragment, its masses), computed
        again only when a cement link has broken since the last call (breaks are for ever, so the
        fragments change only then)."""
        intact = self.sim.link_states()[self._cement] == 0
        top = self._topology
        if top is not None and np.array_equal(top[0], intact):
            return top[1:]
        sim = self.sim
        frags = sim.fragments()
        att = set(sim.attached_to_supports())
        label = np.full(len(self.atoms), -1, np.int64)
        for k, g in enumerate(frags):
            idx = np.searchsorted(self.atoms, np.asarray(g, dtype=np.int64))
            ok = (idx < len(self.atoms)) & (self.atoms[np.minimum(idx, len(self.atoms) - 1)] == g)
            label[idx[ok]] = k
        # main fragment: the largest (ties: lowest atom id); its reference is the release state
        main = max(frags, key=lambda g: (len(g), -g[0])) if frags else []
        mm = np.nonzero(np.isin(self.atom, main))[0]
        attached = np.isin(self.atoms, np.fromiter(att, np.int64, len(att)))
        self._topology = (intact, frags, att, label, attached, main, mm)
        return self._topology[1:]

    def _per_fragment_any(self, label: np.ndarray, flags: np.ndarray, nfrag: int) -> np.ndarray:
        """For each fragment k: is any atom with label k flagged."""
        ok = label >= 0
        return np.bincount(label[ok], weights=flags[ok].astype(np.float64), minlength=nfrag)[:nfrag] > 0

    def measure(self, frame: int) -> dict:
        """The frame's row of metrics.csv: one value per measure of :data:`tcement.run.measures.MEASURES`."""
        sim = self.sim
        x = sim.positions()
        v = sim.velocities()
        t = sim.time - self.t0
        frags, att, label, attached, main, mm = self._fragments()
        na = len(self.atoms)
        sp = np.linalg.norm(v, axis=1)
        starts = self._atom_starts
        aspeed = np.maximum.reduceat(sp[self._by_atom], starts) if na else np.zeros(0)
        if self.ground_h is not None and na:
            on = x[:, 2] - self.ground_h < self.ground_r + self.ground_tol
            aon = np.logical_or.reduceat(on[self._by_atom], starts)
        else:
            aon = np.zeros(na, bool)
        fgr = self._per_fragment_any(label, aon, len(frags))
        grounded = fgr[label] if na else np.zeros(0, bool)
        fatt = self._per_fragment_any(label, attached, len(frags))
        bob_contact = int(self.bob_touches(x))
        if bob_contact and self.t_impact is None:
            self.t_impact = t
        yaw = slide = height = 0.0
        if len(mm):
            height = float(np.ptp(x[mm, 2]))
            yaw = _yaw_deg(self.x0[mm], x[mm])
            slide = float(np.linalg.norm(x[mm, :2].mean(0) - self.x0[mm, :2].mean(0)))
        fd = 0.0
        if len(self.found_masses):
            fd = float(np.linalg.norm(x[self.found_masses] - self.x0[self.found_masses], axis=1).max())
        dmg = sim.damages()[self.cement]
        e = sim.energy()
        self.times.append(t)
        self.own_grounded.append(aon)
        self.labels.append(label.copy())
        self.grounded.append(grounded)
        self.speed.append(aspeed)
        self.attached.append(attached.copy())
        row = {
            "frame": frame, "t": t, "kinetic": e["kinetic"], "potential": e["potential"], "total": e["total"],
            "broken_links": sim.broken_links(), "fragments": len(frags), "attached_atoms": int(attached.sum()),
            "grounded_fragments": int(fgr.sum()), "airborne_fragments": int((~fgr & ~fatt).sum()),
            "max_speed": float(sp[self.mobile_mask].max()) if self.mobile_mask.any() else 0.0,
            "bob_contact": bob_contact, "main_fragment_atoms": len(main), "main_yaw_deg": yaw,
            "main_slide_m": slide, "main_height_m": height, "foundation_displacement_m": fd,
            "max_damage": float(dmg.max()) if len(dmg) else 0.0, "mean_damage": float(dmg.mean()) if len(dmg) else 0.0,
        }
        self.last = {"frags": frags, "att": att, "main": main}
        self.last_x, self.last_v = x, v  # read by the trajectory writer (no second copy from the device)
        return row

    # ---------------------------------------------------------------- outcomes
    def outcomes(self, rows: list) -> dict:
        out: dict = {"t_impact": self.t_impact}
        if not rows:
            return out
        T = np.array(self.times)
        G = np.array(self.grounded) if self.grounded else np.zeros((0, 0), bool)
        S = np.array(self.speed) if self.speed else np.zeros((0, 0))
        A = np.array(self.attached) if self.attached else np.zeros((0, 0), bool)
        t_imp = self.t_impact if self.t_impact is not None else 0.0
        k_imp = int(np.searchsorted(T, t_imp))
        # first post-impact landing: an atom whose fragment touches the ground now, detached,
        # and which was airborne or still attached at the previous frame
        k_land = None
        for k in range(max(k_imp, 1), len(T)):
            new = G[k] & ~A[k] & (~G[k - 1] | A[k - 1])
            if new.any():
                k_land = k
                break
        out["t_first_landing"] = None if k_land is None else float(T[k_land])
        k_after = int(np.searchsorted(T, t_imp + self.impact_window - 1e-9))
        out["impact_window_s"] = self.impact_window
        if self.t_impact is None:
            out["fragments_after_impact"] = None
        else:
            out["fragments_after_impact"] = rows[min(k_after, len(rows) - 1)]["fragments"]
        frags = self.last.get("frags", [])
        att = self.last.get("att", set())
        own = np.array(self.own_grounded) if self.own_grounded else np.zeros((0, 0), bool)
        landings = []
        for g in frags:
            idx = np.array([self.atom_index[int(a)] for a in g if int(a) in self.atom_index], dtype=np.int64)
            if not len(idx) or any(int(a) in att for a in g):
                continue
            # the fragment's own masses: on the ground at each frame; landing = first frame after
            # the impact where they touch the ground while they did not at the frame before
            gr = own[:, idx].any(axis=1)
            rec = {"atoms": [int(a) for a in g], "t_land": None, "t_rest": None, "rest_delay": None,
                   "on_ground_at_impact": bool(gr[min(k_imp, len(gr) - 1)]),
                   "on_ground_end": bool(gr[-1]),
                   "at_rest_end": bool(S[-1, idx].max() < self.rest_speed),
                   "speed_end": float(S[-1, idx].max())}
            for k in range(max(k_imp, 1), len(T)):
                if gr[k] and not gr[k - 1]:
                    rec["t_land"] = float(T[k])
                    slow = S[k:, idx].max(axis=1) < self.rest_speed
                    if slow.any():
                        kr = k + int(np.argmax(slow))
                        rec["t_rest"] = float(T[kr])
                        rec["rest_delay"] = float(T[kr] - T[k])
                    break
            rec["reached_ground"] = bool(rec["t_land"] is not None or rec["on_ground_at_impact"])
            landings.append(rec)
        out["landings"] = landings
        out["all_detached_landed"] = all(r["reached_ground"] for r in landings)
        lt = [r["t_land"] for r in landings if r["t_land"] is not None]
        out["t_all_landed"] = (max(lt) if lt else None) if out["all_detached_landed"] else None
        delays = [r["rest_delay"] for r in landings if r["t_land"] is not None]
        out["max_rest_delay"] = (max(d if d is not None else math.inf for d in delays) if delays else None)
        last = rows[-1]
        out["main_fragment_atoms"] = last["main_fragment_atoms"]
        out["main_yaw_deg"] = last["main_yaw_deg"]
        out["main_slide_m"] = last["main_slide_m"]
        out["main_height_m"] = last["main_height_m"]
        out["main_height_release_m"] = rows[0]["main_height_m"]
        out["max_abs_main_yaw_deg"] = float(max(abs(r["main_yaw_deg"]) for r in rows))
        out["foundation_max_displacement_m"] = float(max(r["foundation_displacement_m"] for r in rows))
        out["fragments_max"] = int(max(r["fragments"] for r in rows))
        apart = [r["t"] for r in rows if r["fragments"] > 1]
        out["t_collapse"] = float(apart[0]) if apart else None  # first frame with more than one fragment
        out["max_damage_final"] = last["max_damage"]
        out["mean_damage_final"] = last["mean_damage"]
        return out

