"""Named slots of the contact grid's small fields: its flags (i32) and its parameters (the
model's real type), shared by the grid (:mod:`.contacts`) and its device funcs
(:mod:`.contact_funcs`)."""

# Slots of ContactGrid.flags (i32).
OVERFLOW = 0  # bits: 1 a grid cell, 2 a neighbour list overflowed at the last rebuild
NEED_REBUILD = 1  # a mass moved more than half the skin since the last build (or none yet)
REBUILDS = 2  # rebuilds so far
STEPS_DONE = 3  # steps a fused parallel launch completed before an overflow stopped it
N_FLAGS = 4

# Slots of ContactGrid.params (the model's real type), written by refill.
P_STIFFNESS = 0  # contact stiffness k, N/m
P_DAMPING = 1  # contact damping z, N s/m
P_HALF_SKIN_SQ = 2  # (skin / 2)^2, m^2: a mass that moved further needs new lists
P_CELL = 3  # grid cell size, m
P_ORIGIN = 4  # grid origin x, y, z in slots 4, 5, 6, m
P_SKIN = 7  # neighbour-list skin, m
P_INV_DT = 8  # 1 / dt, 1/s
N_PARAMS = 16
NO_CONTACT = 2**31 - 1  # first_contact of a big mass that never touched
