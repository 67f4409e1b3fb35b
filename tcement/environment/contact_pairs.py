"""The contacts of a scene on the host (numpy): which pairs of masses touch at given positions,
and the elastic energy of those contacts, for a frame's measures (``Simulation.energy``) and
the tests. The forces are the device's (:mod:`tcement.environment.contact_funcs`).

A pair touches when its masses collide, belong to different atoms, are not joined by an intact
cement link and are closer than the sum of their radii. The pairs come sorted by (i, j), i < j,
so the energy sums them in one fixed order (the same bits however they were found).

Where they come from: the candidate pairs at X(n) and X(n-1) are taken from the device's own
neighbour lists when those lists hold them for sure -- built at positions (``build_pos``) from
which no small mass of either position set has moved more than half the skin, with no rebuild
pending and no overflow: each list then holds every mass of another atom within r_i + r_j + skin
at the build, a superset of the pairs touching at both (one small read back: the lists, their
counts, the build positions and the flags). Otherwise (lists stale, a grid without lists, or
positions that are not the state's) a grid search on the host finds them. The few big masses
(the bob) are outside the lists and checked against every mass here. Either way the exact test
decides, so both ways give the same pairs.
"""

from __future__ import annotations

import numpy as np

from .. import links as L

#: The lists are trusted for positions at most this fraction of the skin from their build
#: (half the skin, less a margin), less the rounding of the positions the device stored and
#: compared (:func:`trusted_move`).
TRUSTED_MOVE = 0.5 * (1.0 - 1e-3)
#: Units in the last place of the largest coordinate that the device's build positions and its
#: distances at the build may be off by (each rounded once or twice in the model's precision).
ROUNDING_ULPS = 4.0


def trusted_move(skin: float, precision: str, extent: float) -> float:
    """How far (m) a mass may have moved from the lists' build for the lists to hold every pair
    touching now: half the ``skin`` less a margin, less the rounding of the model's ``precision``
    at coordinates up to ``extent`` (m). In f32 that rounding is about 1e-7 of the coordinate: a
    scene 1 km from the origin loses 0.5 mm of a 5 mm half skin, and beyond some 20 km the lists
    are never trusted (0 or less: the search answers)."""
    eps = float(np.finfo(np.float32 if precision == "f32" else np.float64).eps)
    return TRUSTED_MOVE * float(skin) - ROUNDING_ULPS * eps * float(extent)


class HostContacts:
    """The contact pairs and energies of a :class:`~tcement.environment.contacts.ContactGrid`'s
    scene at positions given on the host. Reads the grid's radii, collide mask, big masses and
    buffer law, the model's atoms and links, and the state's link latches."""

    def __init__(self, grid):
        self.grid = grid
        #: How the last call found its candidates: "lists" (the device's) or "search".
        self.source = None

    # ------------------------------------------------------------------ pairs
    def pairs(self, x) -> np.ndarray:
        """Touching pairs (i < j, sorted) at ``x`` ((n, 3) m)."""
        cand = self._from_lists([x])
        if cand is None:
            cand = self._by_search(x, 0.0)
        return self._touching(cand, x)

    def pairs_both(self, x, xp) -> tuple:
        """:meth:`pairs` at ``x`` and at ``xp`` (the previous positions), from one set of
        candidates: the device's lists, or one search at ``x`` widened by the largest move
        between the two (two searches when that move is large)."""
        cand = self._from_lists([x, xp])
        if cand is None:
            g = self.grid
            idx = np.nonzero(g.collide_np)[0]
            d = x[idx] - xp[idx]
            move = float(np.sqrt(np.max(np.einsum("ij,ij->i", d, d)))) if len(idx) else 0.0
            if not np.isfinite(move) or move > 0.5 * float(g.radius_np.max(initial=0.0)):
                return self._touching(self._by_search(x, 0.0), x), self._touching(self._by_search(xp, 0.0), xp)
            cand = self._by_search(x, 2.0 * move * (1.0 + 1e-6) + 1e-12)
        return self._touching(cand, x), self._touching(cand, xp)

    # ------------------------------------------------------------------ energy
    def energy(self, x) -> float:
        """Elastic energy (J) of the contacts at ``x``."""
        return self._energy_of(self.pairs(x), x)

    def energy_both(self, x, xp) -> tuple:
        """:meth:`energy` at ``x`` and at ``xp``, from one set of candidates."""
        p, pp = self.pairs_both(x, xp)
        return self._energy_of(p, x), self._energy_of(pp, xp)

    def _energy_of(self, p, x) -> float:
        if not len(p):
            return 0.0
        r = self.grid.radius_np
        d = np.linalg.norm(x[p[:, 0]] - x[p[:, 1]], axis=1)
        return 0.5 * self.grid.params_law.stiffness * float(np.sum((r[p[:, 0]] + r[p[:, 1]] - d) ** 2))

    # ------------------------------------------------------------------ candidates
    def _from_lists(self, xs):
        """Candidates (i < j, sorted; every pair touching at each of ``xs`` among them) from the
        device's neighbour lists and the big masses, or None when the lists may miss some."""
        g = self.grid
        idx = np.nonzero(g.collide_np)[0]
        if g.brute or len(idx) < 2:
            return None
        got = g.lists()
        if got is None:
            return None
        build, nbr, count = got
        small = idx[~np.isin(idx, g.big_np)]
        xs = [np.asarray(x, np.float64) for x in xs]
        if any(x.shape != build.shape for x in xs):
            return None
        extent = max(float(np.max(np.abs(a[small]), initial=0.0)) for a in [build, *xs])
        move = trusted_move(g.params_law.skin, g.model.precision, extent)
        if not move > 0.0:  # (also for NaN)
            return None
        limit = move * move
        for x in xs:
            d = x[small] - build[small]
            moved = np.einsum("ij,ij->i", d, d)
            if not (len(moved) == 0 or np.max(moved) <= limit):  # (also False for NaN)
                return None
        n = g.model.n
        cols = np.arange(nbr.shape[1])
        own = np.broadcast_to(np.arange(n)[:, None], nbr.shape)
        keep = (cols[None, :] < count[:, None]) & (nbr > own)  # each pair once, from its lower mass
        keys = own[keep].astype(np.int64) * n + nbr[keep]  # row by row, each row sorted: sorted keys
        extra = [self._big_pairs(idx, x, 0.0) for x in xs]
        self.source = "lists"
        return self._finish(keys, extra)

    def _by_search(self, x, slack: float) -> np.ndarray:
        """Candidates (i < j, sorted) of colliding masses of different atoms, not joined by an
        intact cement link, whose distance at ``x`` may be below r_i + r_j + ``slack`` (m), by
        a grid search over the small masses (:func:`tcement.neighbours.pairs_within`)."""
        g = self.grid
        r = g.radius_np
        idx = np.nonzero(g.collide_np)[0]
        self.source = "search"
        if len(idx) < 2:
            return np.zeros((0, 2), np.int64)
        from ..neighbours import pairs_within

        # the few big masses against every mass; the others by a search at their own radius (a
        # search at the bob's would bring in most pairs inside each atom)
        small = idx[~np.isin(idx, g.big_np)]
        p = (small[pairs_within(x[small], 2.0 * r[small].max() + slack)] if len(small) > 1
             else np.zeros((0, 2), np.int64))
        atom = g.model.np["atom"]
        p = p[atom[p[:, 0]] != atom[p[:, 1]]]
        n = np.int64(g.model.n)
        return self._finish(p[:, 0] * n + p[:, 1], [self._big_pairs(idx, x, slack)])

    def _big_pairs(self, idx, x, slack: float) -> np.ndarray:
        """Keys i * n + j (i < j) of each big mass with every colliding mass of another atom
        closer than r_i + r_j + ``slack`` at ``x``."""
        g = self.grid
        r, atom, n = g.radius_np, g.model.np["atom"], np.int64(g.model.n)
        out = []
        for b in g.big_np:
            if not g.collide_np[b]:
                continue
            near = idx[np.linalg.norm(x[idx] - x[b], axis=1) < r[idx] + r[b] + slack]
            near = near[(near != b) & (atom[near] != atom[b])]
            out.append(np.minimum(near, b) * n + np.maximum(near, b))
        return np.concatenate(out) if out else np.zeros(0, np.int64)

    def _finish(self, keys, extra) -> np.ndarray:
        """The pairs of ``keys`` (sorted) and of the ``extra`` keys, each once, sorted, less those
        joined by an intact cement link, as an (P, 2) int64 array."""
        g = self.grid
        n = np.int64(g.model.n)
        keys = np.asarray(keys, np.int64)
        more = [e for e in extra if len(e)]
        if more:
            keys = np.unique(np.concatenate([keys, *more]))  # a big-big pair comes twice
        t = g.model.links
        if t.count and len(keys) and np.any(t.type == L.CEMENT):
            st = g.state.link_states(t.count)
            cem = (t.type == L.CEMENT) & (st == 0)
            bp = np.sort(t.pairs[cem].astype(np.int64), axis=1)
            keys = keys[~np.isin(keys, bp[:, 0] * n + bp[:, 1])]
        return np.column_stack([keys // n, keys % n]) if len(keys) else np.zeros((0, 2), np.int64)

    def _touching(self, p, x) -> np.ndarray:
        """The pairs of ``p`` closer than r_i + r_j at ``x``."""
        if not len(p):
            return p
        r = self.grid.radius_np
        d = np.linalg.norm(x[p[:, 0]] - x[p[:, 1]], axis=1)
        return p[d < r[p[:, 0]] + r[p[:, 1]]]
