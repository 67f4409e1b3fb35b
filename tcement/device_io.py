"""Kernels that copy all the fields of a :class:`tcement.model.Model` in from numpy, and all those
of a :class:`tcement.model.State` out to numpy, in one launch each.

Taichi compiles a copy kernel for every field it fills or reads with ``from_numpy`` /
``to_numpy`` (about 20 ms each here: twenty fields a model, seven a state, eight a contact
grid); one kernel of one loop over the longest table costs about as much as one of them.

The model's upload takes six packed arrays, already in the model's precision: per mass (real:
mass, inverse mass; int: fixed flag, atom id, and the CSR start of each of the n + 1 rows), per
CSR entry (real: rest length, stiffness, damping; int: other mass, link, type) and per link
(real: the cement's kc, kr, d_peak, d_break, d_free; int: the two masses). The state's download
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

    rows = max(n + 1, ne, nl)

    @ti.kernel
    def upload(mr: ti.types.ndarray(), mi: ti.types.ndarray(), er: ti.types.ndarray(), ei: ti.types.ndarray(),
               lr: ti.types.ndarray(), li: ti.types.ndarray()):
        for r in range(rows):  # one loop (one task to compile) over the longest of the tables
            if r < n:
                mass[r] = mr[r, 0]
                mass_inv[r] = mr[r, 1]
                mass_fixed[r] = mi[r, 0]
                mass_atom[r] = mi[r, 1]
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

    return upload


#: The state fields :func:`state_download_kernel` reads, in its arguments' order (``State.snapshot``
#: falls back to one ``to_numpy`` per field when ``State.FIELDS`` is not this).
STATE_FIELDS = ("anchor", "offset", "disp", "link_state", "link_break_step", "link_break_pos",
                "link_break_anchor", "entry_dprev")


def state_download_kernel(state):
    """``download(*arrays)``: every per-step field of ``state`` (``State.FIELDS``, in that order:
    anchor, offset, disp, link_state, link_break_step, link_break_pos, link_break_anchor,
    entry_dprev) into numpy arrays of the fields' shapes."""
    na = state.anchor.shape[0]
    nl = state.link_state.shape[0]
    nd = state.entry_dprev.shape[0]
    A, U, D = state.anchor, state.offset, state.disp
    ls, lstep, lpos, lanc = state.link_state, state.link_break_step, state.link_break_pos, state.link_break_anchor
    dprev = state.entry_dprev
    rows = max(2 * na, nl, nd)

    @ti.kernel
    def download(anchor: ti.types.ndarray(), offset: ti.types.ndarray(), disp: ti.types.ndarray(),
                 link_state: ti.types.ndarray(), link_break_step: ti.types.ndarray(),
                 link_break_pos: ti.types.ndarray(), link_break_anchor: ti.types.ndarray(),
                 entry_dprev: ti.types.ndarray()):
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

    return download
