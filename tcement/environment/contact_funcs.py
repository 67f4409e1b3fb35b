"""The contact grid's device side: the Taichi funcs that the step kernels inline to rebuild the
grid and neighbour lists, sum contact forces and notice when the lists go stale.

How the grid works (cells, lists, the skin, overflows, big masses, cemented pairs) is told in
:mod:`tcement.environment.contacts`, which owns the fields; this module only reads and writes
them. :func:`make` assembles the three funcs the solver asks for from named pieces:

- geometry: a mass's position and the vector between two masses in a state buffer, a point's
  grid cell;
- the rebuild: clear the cells, bin the masses, sort each cell, build each mass's sorted list
  (with the cement link joining each listed pair), then count the rebuild;
- the force: which pairs touch (other atom, closer than the radii's sum, no intact cement) and
  the visco-elastic buffer's force, summed over the list in increasing index order;
- the staleness check after each mass's step.
"""

import taichi as ti

from .. import links as L
from .contact_slots import (NEED_REBUILD, OVERFLOW, P_CELL, P_DAMPING, P_HALF_SKIN_SQ, P_INV_DT, P_ORIGIN, P_SKIN,
                       P_STIFFNESS, REBUILDS, STEPS_DONE)


def make(grid, serial_rebuild: bool):
    """``(rebuild, force, check_moved)``, Taichi funcs on ``grid``'s fields:

    ``rebuild(bx, active, sidx)``: rebuild the grid and lists from buffer ``bx`` when ``active``
    (this step runs) and NEED_REBUILD is set; an overflow records ``sidx`` (the step's index in
    the launch) in STEPS_DONE. With ``serial_rebuild`` its loops run one after another on one
    thread (the caller puts it under a top-level ``if``: a CPU rebuild is rare and this avoids
    paying a thread-pool dispatch for each of its loops at every step); otherwise each loop is a
    parallel loop whose body checks the flag (GPUs).
    ``force(i, di, bc, step)``: the contact force on mass i (N) in buffer ``bc``, ``di`` its
    D(n); a big mass in contact records ``step`` in ``first_contact`` (the impact, found without
    a read back).
    ``check_moved(i, xnew)``: raise NEED_REBUILD when mass i ends the step more than half the
    skin away from where the lists were built.
    """
    geo = _geometry(grid)
    return _rebuild(grid, geo, serial_rebuild), _force(grid, geo), _check_moved(grid)


class _Geometry:
    """Position funcs shared by the pieces: ``pos(i, b)``, ``rel(i, j, b)``, ``cell_of(p)``."""

    def __init__(self, pos, rel, cell_of):
        self.pos, self.rel, self.cell_of = pos, rel, cell_of


def _geometry(grid) -> _Geometry:
    params = grid.params
    nx, ny, nz = (int(v) for v in grid.dims)
    A, U = grid.state.anchor, grid.state.offset

    @ti.func
    def cell_of(p):
        """The grid cell (clamped to the box: outside masses go to the border cells) of point p."""
        inv = 1.0 / params[P_CELL]
        cx = ti.cast(ti.floor((p[0] - params[P_ORIGIN]) * inv), ti.i32)
        cy = ti.cast(ti.floor((p[1] - params[P_ORIGIN + 1]) * inv), ti.i32)
        cz = ti.cast(ti.floor((p[2] - params[P_ORIGIN + 2]) * inv), ti.i32)
        return ti.Vector([ti.max(0, ti.min(nx - 1, cx)), ti.max(0, ti.min(ny - 1, cy)),
                          ti.max(0, ti.min(nz - 1, cz))])

    @ti.func
    def pos(i, b):
        """X of mass i in state buffer b (anchor + offset), m."""
        return A[i] + U[b, i]

    @ti.func
    def rel(i, j, b):
        """X_i - X_j in buffer b, as precise as the distance itself."""
        return (A[i] - A[j]) + (U[b, i] - U[b, j])

    return _Geometry(pos, rel, cell_of)


@ti.func
def _sort_slice(arr: ti.template(), base, m):
    """Insertion sort of arr[base : base + m] (short lists: cells, neighbour lists)."""
    for a in range(1, m):
        v = arr[base + a]
        b = a - 1
        while b >= 0:
            if arr[base + b] > v:
                arr[base + b + 1] = arr[base + b]
                b -= 1
            else:
                break
        arr[base + b + 1] = v


def _rebuild(grid, geo: _Geometry, serial_rebuild: bool):
    M = grid.model
    n = M.n
    cap, ncap, ncell = grid.capacity, grid.list_capacity, grid.ncell
    nx, ny, nz = (int(v) for v in grid.dims)
    params, collide, is_big, radius = grid.params, grid.collide, grid.is_big, grid.radius
    cell_count, cell_items, build_pos = grid.cell_count, grid.cell_items, grid.build_pos
    nbr_list, nbr_count, nbr_cement, flags = grid.nbr_list, grid.nbr_count, grid.nbr_cement, grid.flags
    atom = M.mass_atom
    start, e_nbr, e_type, e_link = M.csr_start, M.entry_nbr, M.entry_type, M.entry_link
    has_cement = M.has_cement
    guarded = not serial_rebuild
    pos, rel, cell_of = geo.pos, geo.rel, geo.cell_of

    @ti.func
    def on(active):
        """Work to do in the guarded (parallel) form: this step runs, a rebuild is due and
        none failed. (In the serial form the caller has checked that once.)"""
        ok = True
        if ti.static(guarded):
            ok = active and flags[NEED_REBUILD] != 0 and flags[OVERFLOW] == 0
        return ok

    @ti.func
    def clear_cells(active):
        for c in range(ncell):
            if on(active):
                cell_count[c] = 0

    @ti.func
    def bin_masses(bx, active, sidx):
        """Each small colliding mass into its cell (an atomic slot per cell: the order within a
        cell is arbitrary until sort_cells); a full cell flags an overflow."""
        for i in range(n):
            if on(active):
                build_pos[i] = pos(i, bx)
                if collide[i] != 0 and is_big[i] == 0:
                    cc = cell_of(build_pos[i])
                    c = (cc[0] * ny + cc[1]) * nz + cc[2]
                    slot = ti.atomic_add(cell_count[c], 1)
                    if slot < cap:
                        cell_items[c * cap + slot] = i
                    else:
                        ti.atomic_or(flags[OVERFLOW], 1)
                        flags[STEPS_DONE] = sidx

    @ti.func
    def sort_cells(active):
        for c in range(ncell):
            if on(active):
                _sort_slice(cell_items, c * cap, ti.min(cell_count[c], cap))  # determinism

    @ti.func
    def list_cement(i, cnt):
        """For each listed pair of i, the cement link joining it: -1 none, -2 several (scan)."""
        for a in range(cnt):
            j = nbr_list[i * ncap + a]
            cl = -1
            for e in range(start[i], start[i + 1]):
                if e_nbr[e] == j and e_type[e] == L.CEMENT:
                    cl = e_link[e] if cl == -1 else -2
            nbr_cement[i * ncap + a] = cl

    @ti.func
    def build_lists(bx, active, sidx):
        """Each small colliding mass's list: every mass of another atom in the 27 cells around
        its own within r_i + r_j + skin, sorted by index; a full list flags an overflow."""
        for i in range(n):
            if on(active):
                cnt = 0
                if collide[i] != 0 and is_big[i] == 0:
                    cc = cell_of(build_pos[i])
                    ai = atom[i]
                    for o in range(27):
                        qx, qy, qz = cc[0] + o // 9 - 1, cc[1] + (o // 3) % 3 - 1, cc[2] + o % 3 - 1
                        if qx >= 0 and qx < nx and qy >= 0 and qy < ny and qz >= 0 and qz < nz:
                            c = (qx * ny + qy) * nz + qz
                            m = ti.min(cell_count[c], cap)
                            for s in range(m):
                                j = cell_items[c * cap + s]
                                if j != i and atom[j] != ai:
                                    dx = rel(i, j, bx)
                                    rr = radius[i] + radius[j] + params[P_SKIN]
                                    if dx.dot(dx) < rr * rr:
                                        if cnt < ncap:
                                            nbr_list[i * ncap + cnt] = j
                                        cnt += 1
                    if cnt > ncap:
                        ti.atomic_or(flags[OVERFLOW], 2)
                        flags[STEPS_DONE] = sidx
                        cnt = ncap
                    _sort_slice(nbr_list, i * ncap, cnt)
                    if ti.static(has_cement):
                        list_cement(i, cnt)
                nbr_count[i] = cnt

    @ti.func
    def count_rebuild(active):
        # A loop of one pass: in the guarded form it is a task of its own, run after the list
        # loop has finished on every thread, so it sees that loop's overflow flag.
        for _ in range(1):
            if on(active) and flags[OVERFLOW] == 0:  # count only rebuilds that succeeded
                flags[REBUILDS] += 1
                flags[NEED_REBUILD] = 0

    @ti.func
    def rebuild_loops(bx, active, sidx):
        clear_cells(active)
        bin_masses(bx, active, sidx)
        sort_cells(active)
        build_lists(bx, active, sidx)
        count_rebuild(active)

    brute = grid.brute

    @ti.func
    def rebuild(bx, active, sidx):
        if ti.static(brute):
            pass
        elif ti.static(serial_rebuild):
            if active and flags[NEED_REBUILD] != 0 and flags[OVERFLOW] == 0:
                rebuild_loops(bx, active, sidx)
        else:
            rebuild_loops(bx, active, sidx)

    return rebuild


def _force(grid, geo: _Geometry):
    M, S = grid.model, grid.state
    n = M.n
    R = M.real
    ncap = grid.list_capacity
    params, collide, is_big, radius = grid.params, grid.collide, grid.is_big, grid.radius
    nbr_list, nbr_count, nbr_cement = grid.nbr_list, grid.nbr_count, grid.nbr_cement
    first_contact, big_list, nbig = grid.first_contact, grid.big_list, grid.nbig
    atom = M.mass_atom
    start, e_nbr, e_type, e_link = M.csr_start, M.entry_nbr, M.entry_type, M.entry_link
    lstate, D = S.link_state, S.disp
    has_cement, damped, brute = M.has_cement, grid.damped, grid.brute
    rel = geo.rel

    @ti.func
    def cemented(i, j):
        """An intact cement link joins i and j (a scan of i's links)."""
        held = False
        for e in range(start[i], start[i + 1]):
            if e_nbr[e] == j and e_type[e] == L.CEMENT:
                if lstate[e_link[e]] == 0:
                    held = True
        return held

    @ti.func
    def is_contact(i, j, bc):
        """True when j touches i: other atom, closer than r_i + r_j, no intact cement."""
        ok = False
        if j != i and atom[j] != atom[i] and collide[j] != 0:
            dx = rel(i, j, bc)
            rr = radius[i] + radius[j]
            if dx.dot(dx) < rr * rr:
                ok = True
                if ti.static(has_cement):
                    ok = not cemented(i, j)
        return ok

    @ti.func
    def is_listed_contact(i, a, j, bc):
        """is_contact for entry a of i's list (another atom's collider by construction), with
        the joining cement link looked up at the list's build."""
        dx = rel(i, j, bc)
        rr = radius[i] + radius[j]
        ok = dx.dot(dx) < rr * rr
        if ti.static(has_cement):
            if ok:
                cl = nbr_cement[a]
                if cl >= 0:
                    ok = lstate[cl] != 0
                elif cl == -2:
                    ok = not cemented(i, j)
        return ok

    @ti.func
    def pair_force(i, j, di, bc):
        """Force on i from its contact with j (N); di = D(n) of i."""
        dx = rel(i, j, bc)
        d = ti.sqrt(dx.dot(dx))
        rr = radius[i] + radius[j]
        fs = params[P_STIFFNESS] * (rr - d)
        if ti.static(damped):
            dpx = dx - (di - D[bc, j])  # X_i(n-1) - X_j(n-1)
            fs -= params[P_DAMPING] * (d - ti.sqrt(dpx.dot(dpx))) * params[P_INV_DT]
        out = ti.Vector([0.0, 0.0, 0.0], dt=R)
        if d > 0.0:
            out = (fs / d) * dx
        return out

    @ti.func
    def force(i, di, bc, step):
        f = ti.Vector([0.0, 0.0, 0.0], dt=R)
        if collide[i] != 0:
            # Summed in increasing index order of the other mass (the list is sorted), so
            # the sum is bit-identical to a brute-force scan over all masses. Big masses
            # (the bob) are checked every step.
            if ti.static(brute):
                for j in range(n):
                    if is_contact(i, j, bc):
                        f += pair_force(i, j, di, bc)
            elif is_big[i] != 0:
                touched = False
                for j in range(n):
                    if is_contact(i, j, bc):
                        f += pair_force(i, j, di, bc)
                        touched = True
                if touched and step < first_contact[i]:
                    first_contact[i] = step
            else:
                base = i * ncap
                for a in range(nbr_count[i]):
                    j = nbr_list[base + a]
                    if is_listed_contact(i, base + a, j, bc):
                        f += pair_force(i, j, di, bc)
                for bb in range(nbig):
                    j = big_list[bb]
                    if is_contact(i, j, bc):
                        f += pair_force(i, j, di, bc)
        return f

    return force


def _check_moved(grid):
    params, collide, is_big, build_pos, flags = grid.params, grid.collide, grid.is_big, grid.build_pos, grid.flags
    brute = grid.brute

    @ti.func
    def check_moved(i, xnew):
        if ti.static(not brute):
            if collide[i] != 0 and is_big[i] == 0:
                if (xnew - build_pos[i]).norm_sqr() > params[P_HALF_SKIN_SQ]:
                    flags[NEED_REBUILD] = 1

    return check_moved
