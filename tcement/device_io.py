"""Kernels that copy all the fields of a :class:`tcement.model.Model` in from numpy, and all those
of a :class:`tcement.model.State` out to numpy, in one launch each.

Taichi compiles a copy kernel for every field it fills or reads with ``from_numpy`` /
``to_numpy`` (about 20 ms each here: twenty fields a model, seven a state, eight a contact
grid); one kernel of one loop over the longest table costs about as much as one of them.

The model's upload takes seven packed arrays, already in the model's precision: per mass (real:
mass, inverse mass; int: fixed flag, atom id, the CSR start of each of the n + 1 rows, and the
motion of a driven mass), per CSR entry (real: rest length, stiffness, damping; int: other mass,
link, type), per link (real: the model's ``device_link_columns()``, those of
``Model.DEVICE_LINK_COLUMNS`` it has: the cement's kc, kr, d_peak, d_break, d_free and its
fatigue exponent, endurance and hysteresis; int: the two masses), and the driven masses' origins
(float64, whatever the precision). The state's download writes numpy arrays of the fields'
own shapes and types (``State.snapshot``, and the per-frame reads of ``State``), and its upload
writes them back (``State.restore``, ``State.set``, ``State.reset``): a run launches these two
kernels for its state instead of one Taichi copy kernel per field and direction.

Both state kernels take a ``parts`` argument, a sum of the ``PART_*`` bits, and copy only the
fields of those parts (a frame's measures read no damped lengths; a write of positions touches
nothing else), so one compiled kernel serves every use.

(Kept apart from model.py, whose ``from __future__ import annotations`` would turn the kernels'
parameter annotations into strings, which Taichi does not read.)
"""

import taichi as ti


def upload_kernel(model):
    """The upload kernel of ``model`` (a closure over its fields): it writes every row of the
    fields (the entry and link rows of the model's capacity), so it serves each scene a slot
    takes (:meth:`tcement.model.Model.refill`) whatever its link count."""
    n, ne, nl = model.n, model.entry_capacity, model.link_capacity
    mass, mass_inv, mass_fixed, mass_atom, csr_start = (model.mass, model.mass_inv, model.mass_fixed, model.mass_atom,
                                                         model.csr_start)
    e_nbr, e_link, e_type, e_rest, e_k, e_z = (model.entry_nbr, model.entry_link, model.entry_type, model.entry_rest,
                                               model.entry_k, model.entry_z)
    l_i, l_j = model.link_i, model.link_j
    # the type-specific per-link fields this model uploads, in the columns of lr
    per_link = [getattr(model, f"link_{column}") for column in model.device_link_columns()]
    drv = model.has_drive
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
                for c in ti.static(range(len(per_link))):
                    per_link[c][r] = lr[r, c]

    return upload


#: The state fields the state kernels copy, in their arguments' order (``State`` falls back to
#: one ``to_numpy`` / ``from_numpy`` per field when ``State.FIELDS`` is not this).
STATE_FIELDS = ("anchor", "offset", "disp", "link_state", "link_break_step", "link_break_pos",
                "link_break_anchor", "entry_dprev", "link_damage", "link_cycle")
#: The parts of a state the kernels copy (``parts``, a sum of these): positions (anchor, offset,
#: disp), the per-link state (link_state, link_break_step, link_break_pos, link_break_anchor), the
#: damped lengths (entry_dprev) and the fatigue counter (link_damage, link_cycle).
PART_POSITIONS, PART_LINKS, PART_DAMPED, PART_FATIGUE = 1, 2, 4, 8
PART_ALL = PART_POSITIONS | PART_LINKS | PART_DAMPED | PART_FATIGUE
#: The fields of each part.
PARTS = {PART_POSITIONS: ("anchor", "offset", "disp"),
         PART_LINKS: ("link_state", "link_break_step", "link_break_pos", "link_break_anchor"),
         PART_DAMPED: ("entry_dprev",), PART_FATIGUE: ("link_damage", "link_cycle")}


def fields_of(parts: int) -> tuple:
    """The names of the state fields in ``parts`` (a sum of ``PART_*``), in STATE_FIELDS' order."""
    names = {name for bit, group in PARTS.items() if parts & bit for name in group}
    return tuple(name for name in STATE_FIELDS if name in names)


def _state_sizes(state):
    """(masses, links, damped entries, fatigue links, rows of the one loop) of ``state``'s fields."""
    na = state.anchor.shape[0]
    nl = state.link_state.shape[0]
    nd = state.entry_dprev.shape[0]
    nf = state.link_damage.shape[1]
    return na, nl, nd, nf, max(2 * na, nl, nd, 2 * nf)


def state_download_kernel(state):
    """``download(*arrays, parts)``: the per-step fields of ``state`` (``STATE_FIELDS``, in that
    order) of the ``parts`` named (``PART_*`` bits) into numpy arrays of the fields' shapes;
    the arrays of the other parts are not touched (any arrays of the right dimensions and types)."""
    return _state_copy_kernel(state, False)


def state_upload_kernel(state):
    """``upload(*arrays, parts)``: the mirror of :func:`state_download_kernel`, numpy arrays of
    the fields' shapes and types into the fields of the ``parts`` named."""
    return _state_copy_kernel(state, True)


def _state_copy_kernel(state, up: bool):
    """The kernel of either direction: ``up`` from the arrays to the fields, else back."""
    na, nl, nd, nf, rows = _state_sizes(state)
    A, U, D = state.anchor, state.offset, state.disp
    ls, lstep, lpos, lanc = state.link_state, state.link_break_step, state.link_break_pos, state.link_break_anchor
    dprev = state.entry_dprev
    dmg, cyc = state.link_damage, state.link_cycle

    @ti.kernel
    def copy(anchor: ti.types.ndarray(), offset: ti.types.ndarray(), disp: ti.types.ndarray(),
             link_state: ti.types.ndarray(), link_break_step: ti.types.ndarray(),
             link_break_pos: ti.types.ndarray(), link_break_anchor: ti.types.ndarray(),
             entry_dprev: ti.types.ndarray(), link_damage: ti.types.ndarray(),
             link_cycle: ti.types.ndarray(), parts: ti.i32):
        for r in range(rows):
            pos, links, damped, tired = (parts & 1) != 0, (parts & 2) != 0, (parts & 4) != 0, (parts & 8) != 0
            if pos and r < na:
                for c in ti.static(range(3)):
                    if ti.static(up):
                        A[r][c] = anchor[r, c]
                    else:
                        anchor[r, c] = A[r][c]
            if pos and r < 2 * na:
                b, i = r // na, r % na
                for c in ti.static(range(3)):
                    if ti.static(up):
                        U[b, i][c], D[b, i][c] = offset[b, i, c], disp[b, i, c]
                    else:
                        offset[b, i, c], disp[b, i, c] = U[b, i][c], D[b, i][c]
            if links and r < nl:
                if ti.static(up):
                    ls[r], lstep[r] = link_state[r], link_break_step[r]
                else:
                    link_state[r], link_break_step[r] = ls[r], lstep[r]
                for c in ti.static(range(3)):
                    if ti.static(up):
                        lpos[r][c], lanc[r][c] = link_break_pos[r, c], link_break_anchor[r, c]
                    else:
                        link_break_pos[r, c], link_break_anchor[r, c] = lpos[r][c], lanc[r][c]
            if damped and r < nd:
                if ti.static(up):
                    dprev[r] = entry_dprev[r]
                else:
                    entry_dprev[r] = dprev[r]
            if tired and r < 2 * nf:
                b, l = r // nf, r % nf
                if ti.static(up):
                    dmg[b, l] = link_damage[b, l]
                else:
                    link_damage[b, l] = dmg[b, l]
                for c in ti.static(range(2)):
                    if ti.static(up):
                        cyc[b, l][c] = link_cycle[b, l, c]
                    else:
                        link_cycle[b, l, c] = cyc[b, l][c]

    return copy
