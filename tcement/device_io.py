"""Kernels that copy all the fields of a :class:`tcement.model.Model` in from numpy, and all those
of a :class:`tcement.model.State` out to numpy, in one launch each.

Taichi compiles a copy kernel for every field it fills or reads with ``from_numpy`` /
``to_numpy`` (about 20 ms each here: twenty fields a model, seven a state, eight a contact
grid); one kernel of one loop over the longest table costs about as much as one of them.

The model's upload takes seven packed arrays, already in the model's precision: per mass (real:
mass, inverse mass; int: fixed flag, atom id, the CSR start of each of the n + 1 rows, and the
motion of a driven mass), per CSR entry (real: rest length, stiffness, damping; int: other mass,
link, type), per link (real: the cement's kc, kr, d_peak, d_break, d_free and its fatigue
exponent, endurance and hysteresis; int: the two masses), and the driven masses' origins
(float64, whatever the precision). The state's download
writes numpy arrays of the fields' own shapes and types (``State.snapshot``).

(Kept apart from model.py, whose ``from __future__ import annotations`` would turn the kernels'
parameter annotations into strings, which Taichi does not read.)
"""

import taichi as ti


def upload_kernel(model):
    """The upload kernel of ``model`` (a closure over its fields)."""
    n, ne, nl = model.n, model.n_entries, model.nl
    cem = model.has_cement
    mass, mass_inv, mass_fixed, mass_atom, csr_start = (model.mass, model.mass_inv, model.mass_fixed, model.mass_atom,
                                                         model.csr_start)
    e_nbr, e_link, e_type, e_rest, e_k, e_z = (model.entry_nbr, model.entry_link, model.entry_type, model.entry_rest,
                                               model.entry_k, model.entry_z)
    l_i, l_j = model.link_i, model.link_j
    kc, kr, dpeak, dbreak, dfree = model.link_kc, model.link_kr, model.link_dpeak, model.link_dbreak, model.link_dfree
    fat, drv = model.has_fatigue, model.has_drive
    fm, fe, fh = model.link_fat_m, model.link_fat_e, model.link_fat_h
    m_drive, m_origin = model.mass_drive, model.drive_origin

    rows = max(n + 1, ne, nl)

    @ti.kernel
    def upload(mr: ti.types.ndarray(), mi: ti.types.ndarray(), er: ti.types.ndarray(), ei: ti.types.ndarray(),
               lr: ti.types.ndarray(), li: ti.types.ndarray(), do: ti.types.ndarray()):
        for r in range(rows):  # one loop (one task to compile) over the longest of the tables
            if r < n:
                mass[r] = mr[r, 0]
                mass_inv[r] = mr[r, 1]
                mass_fixed[r] = mi[r, 0]
                mass_atom[r] = mi[r, 1]
                if ti.static(drv):
                    m_drive[r] = mi[r, 3]
                    m_origin[r] = ti.Vector([do[r, 0], do[r, 1], do[r, 2]])
            if r < n + 1:
                csr_start[r] = mi[r, 2]
            if r < ne:
                e_nbr[r] = ei[r, 0]
                e_link[r] = ei[r, 1]
                e_type[r] = ei[r, 2]
                e_rest[r] = er[r, 0]
                e_k[r] = er[r, 1]
                e_z[r] = er[r, 2]
            if r < nl:
                l_i[r] = li[r, 0]
                l_j[r] = li[r, 1]
                if ti.static(cem):
                    kc[r] = lr[r, 0]
                    kr[r] = lr[r, 1]
                    dpeak[r] = lr[r, 2]
                    dbreak[r] = lr[r, 3]
                    dfree[r] = lr[r, 4]
                    if ti.static(fat):
                        fm[r] = lr[r, 5]
                        fe[r] = lr[r, 6]
                        fh[r] = lr[r, 7]

    return upload


#: The state fields :func:`state_download_kernel` reads, in its arguments' order (``State.snapshot``
#: falls back to one ``to_numpy`` per field when ``State.FIELDS`` is not this).
STATE_FIELDS = ("anchor", "offset", "disp", "link_state", "link_break_step", "link_break_pos",
                "link_break_anchor", "entry_dprev", "link_damage", "link_cycle")


def state_download_kernel(state):
    """``download(*arrays)``: every per-step field of ``state`` (``State.FIELDS``, in that order:
    anchor, offset, disp, link_state, link_break_step, link_break_pos, link_break_anchor,
    entry_dprev, and the fatigue counter's two buffers link_damage, link_cycle) into numpy arrays
    of the fields' shapes."""
    na = state.anchor.shape[0]
    nl = state.link_state.shape[0]
    nd = state.entry_dprev.shape[0]
    A, U, D = state.anchor, state.offset, state.disp
    ls, lstep, lpos, lanc = state.link_state, state.link_break_step, state.link_break_pos, state.link_break_anchor
    dprev = state.entry_dprev
    dmg, cyc = state.link_damage, state.link_cycle
    nf = state.link_damage.shape[1]
    rows = max(2 * na, nl, nd, 2 * nf)

    @ti.kernel
    def download(anchor: ti.types.ndarray(), offset: ti.types.ndarray(), disp: ti.types.ndarray(),
                 link_state: ti.types.ndarray(), link_break_step: ti.types.ndarray(),
                 link_break_pos: ti.types.ndarray(), link_break_anchor: ti.types.ndarray(),
                 entry_dprev: ti.types.ndarray(), link_damage: ti.types.ndarray(),
                 link_cycle: ti.types.ndarray()):
        for r in range(rows):
            if r < na:
                for c in ti.static(range(3)):
                    anchor[r, c] = A[r][c]
            if r < 2 * na:
                b, i = r // na, r % na
                for c in ti.static(range(3)):
                    offset[b, i, c] = U[b, i][c]
                    disp[b, i, c] = D[b, i][c]
            if r < nl:
                link_state[r] = ls[r]
                link_break_step[r] = lstep[r]
                for c in ti.static(range(3)):
                    link_break_pos[r, c] = lpos[r][c]
                    link_break_anchor[r, c] = lanc[r][c]
            if r < nd:
                entry_dprev[r] = dprev[r]
            if r < 2 * nf:
                b, l = r // nf, r % nf
                link_damage[b, l] = dmg[b, l]
                for c in ti.static(range(2)):
                    link_cycle[b, l, c] = cyc[b, l][c]

    return download
