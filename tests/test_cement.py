"""The instantaneous cement set: profile, P1, P2, P3, tension-only breaking, fragments."""

import numpy as np
import pytest

import tcement as tc
from tcement import links as L
from tcement import reference
from tcement.cement import connected_components, fragments

G0 = (0.0, 0.0, 0.0)
CEM = dict(stiffness=500.0, compression_stiffness=800.0, repulsion_stiffness=60.0, peak_ratio=1.02,
           break_ratio=1.05, free_ratio=1.09)


def sample_profile(d, d0=0.01, precision="f64", params=None):
    """Measured scalar force of one cement link at each distance in ``d`` (one pair per sample,
    mass 2 fixed), from a single Verlet step at rest: F = m (X1 - 2 X0 + X-1) / T^2."""
    b = tc.SceneBuilder(gravity=G0)
    n = len(d)
    m, dt = 0.01, 1e-4
    for k, dk in enumerate(d):
        y = 0.1 * k
        i = b.add_mass((dk, y, 0.0), mass=m)
        j = b.add_mass((0.0, y, 0.0), mass=1.0, fixed=True)
        b.add_link(i, j, tc.Cement(**(CEM if params is None else params)), rest_length=d0)
    sim = b.finalize(dt=dt, precision=precision, check_stability=False)
    x0 = sim.positions()
    sim.step(1)
    x1 = sim.positions()
    fx = m * (x1[0::2, 0] - x0[0::2, 0]) / dt ** 2  # X-1 = X0 (at rest)
    return fx, sim


def test_force_profile_matches_zone_formulas():
    d0 = 0.01
    k, kc, kr = CEM["stiffness"], CEM["compression_stiffness"], CEM["repulsion_stiffness"]
    dp, db, df = 1.02 * d0, 1.05 * d0, 1.09 * d0
    d = np.array([0.7, 0.9, 0.99, 1.0, 1.01, 1.02, 1.03, 1.045, 1.05, 1.06, 1.07, 1.08, 1.089, 1.1, 1.3]) * d0
    f, sim = sample_profile(d, d0)
    fpeak = k * (dp - d0)
    expect = []
    for x in d:
        if x < d0:
            expect.append(kc * (d0 - x))  # zone 1: repulsion
        elif x < dp:
            expect.append(-k * (x - d0))  # zone 2 rising: attraction
        elif x < db:
            expect.append(-fpeak * (db - x) / (db - dp))  # zone 2 falling
        elif x < df:
            expect.append(kr * min(x - db, df - x))  # zone 3: small repulsion
        else:
            expect.append(0.0)  # zone 4
    expect = np.array(expect)
    assert np.allclose(f, expect, rtol=1e-7, atol=1e-9 * fpeak), np.c_[d / d0, f, expect]
    # signs per zone, as in the paper's figure 5
    assert np.all(f[d < d0] > 0) and np.all(f[(d > d0) & (d < db)] < 0)
    assert np.all(f[(d > db) & (d < df)] > 0) and np.all(f[d >= df] == 0)
    # zone 3 gives little energy compared with the cohesion
    e = L.cement_energy(np.array([db, df]), d0, k, kc, kr, dp, db, df)
    assert (e[0] - e[1]) < 0.2 * e[0]
    # the samples beyond d_free latched as broken, the others did not
    st = sim.link_states()
    assert np.array_equal(st.astype(bool), d >= df)


def test_compression_and_repulsion_stiffness_defaults_follow_the_documented_formula():
    """tc.Cement(stiffness=k) alone: zone 1 pushes with k (d0 - d), zone 3 with 0.1 k times the
    distance to the nearer of d_break, d_free (default ratios 1.01, 1.03, 1.06), as documented;
    written out here rather than read from the link table the kernel also reads."""
    d0, k = 0.01, 700.0
    d = np.array([0.8, 0.95, 0.999, 1.035, 1.04, 1.045, 1.055]) * d0
    f, sim = sample_profile(d, d0, params=dict(stiffness=k))
    expect = np.where(d < d0, k * (d0 - d), 0.1 * k * np.minimum(d - 1.03 * d0, 1.06 * d0 - d))
    assert np.allclose(f, expect, rtol=1e-7, atol=1e-12), np.c_[d / d0, f, expect]
    assert np.all(f > 0)
    sim.close()


def test_energy_is_minus_integral_of_force():
    d0 = 0.01
    args = (d0, 500.0, 800.0, 60.0, 1.02 * d0, 1.05 * d0, 1.09 * d0)
    d = np.linspace(0.6 * d0, 1.2 * d0, 20001)
    f = L.cement_force(d, *args)
    e = L.cement_energy(d, *args)
    integral = -np.concatenate([[0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(d))])
    i0 = np.argmin(np.abs(d - d0))
    assert np.allclose(e - e[i0], integral - integral[i0], atol=1e-6 * e.max())


def cemented_pair(precision="f64", velocity=0.0, collisions=False, cement=None, contact=0.0105):
    """Two cubes side by side along x, one mesh length (1 cm) apart, cemented across the gap."""
    b = tc.SceneBuilder(gravity=G0)
    cube = tc.atoms.cube()
    a = b.add_atom(cube, position=(0.0, 0.0, 0.0), velocity=(-velocity, 0, 0))
    c = b.add_atom(cube, position=(0.02, 0.0, 0.0), velocity=(velocity, 0, 0))
    if collisions:
        b.enable_collisions(tc.ViscoElasticBuffer(stiffness=2000.0, threshold=0.01, damping=0.0))
    links = b.cement(cement or tc.Cement(**CEM), contact_distance=contact)
    return b, a, c, links


def test_p2_rest_lengths_equal_distances_and_zero_force():
    b, a, c, links = cemented_pair()
    t = b.link_table()
    x = b.positions()
    d = np.linalg.norm(x[t.pairs[links, 0]] - x[t.pairs[links, 1]], axis=1)
    assert len(links) == 4  # the four facing corners
    assert np.array_equal(t.rest[links], d)  # exactly
    assert np.all(t.type[links] == L.CEMENT)
    # zero net cement force at the rest piled state, in the reference and in the kernel
    f, _, _ = reference.link_forces(t, x, x, 1e-4, np.zeros(t.count, np.int32))
    assert np.all(f[links] == 0.0)
    sim = b.finalize(dt=1e-4, precision="f64")
    x0 = sim.positions()
    sim.step(100)
    assert np.max(np.abs(sim.positions() - x0)) < 1e-12  # the pile stays where it was set


def test_p2_on_running_simulation_settled_positions():
    """Settle a stack under gravity, then set cement between two steps: rest = distance there."""
    b = tc.SceneBuilder(gravity=(0, 0, -9.81), medium_damping=0.02)
    cube = tc.atoms.cube()
    b.add_atom(cube, position=(0, 0, 0), fixed=True)
    top = b.add_atom(cube, position=(0, 0, 0.0205))
    b.enable_collisions(tc.ViscoElasticBuffer(stiffness=3000.0, threshold=0.01, damping=0.05))
    sim = b.finalize(dt=1e-4, precision="f64")
    sim.step(3000)
    x_before, xp_before = sim.positions(), sim.previous_positions()
    step = sim.steps
    new = sim.cement(tc.Cement(**CEM), contact_distance=0.0105)
    assert len(new) == 4
    assert sim.steps == step
    assert np.array_equal(sim.positions(), x_before) and np.array_equal(sim.previous_positions(), xp_before)
    t = sim.model.links
    d = np.linalg.norm(x_before[t.pairs[new, 0]] - x_before[t.pairs[new, 1]], axis=1)
    assert np.array_equal(t.rest[new], d)
    sim.step(3000)
    assert sim.broken_links() == 0
    assert sim.fragments() == [[top]]


def test_p1_cyclic_load_keeps_mean_relative_position():
    """A light cyclic pull on one cemented cube (a driver moved sinusoidally, soft spring): the
    mean relative position over whole cycles stays the rest one (drift < 1e-3 mesh lengths),
    and no cement breaks. The contact distance takes the face diagonals too (12 links): four
    parallel links alone would leave the joint free to shear."""
    b, a, c, links = cemented_pair(cement=tc.Cement(stiffness=2000.0, damping=2.0, peak_ratio=1.05,
                                                   break_ratio=1.2, free_ratio=1.3), contact=0.0145)
    fa = b.atom_masses(a)
    b.fasten(fa)  # hold the first cube
    mc = b.atom_masses(c)
    driver = b.add_mass((0.05, 0.0, 0.005), mass=1.0, fixed=True)
    for i in mc:
        b.add_link(int(i), driver, tc.ViscoElastic(stiffness=20.0))
    dt = 1e-4
    sim = b.finalize(dt=dt, precision="f64")
    x0 = sim.positions()
    rel0 = x0[mc].mean(0) - x0[fa].mean(0)
    period = 0.05
    amp = 0.001  # m of driver motion: ~2 % of the cement's breaking stretch force
    rels = []
    nper = int(round(period / dt))
    for k in range(8 * 50):
        x = sim.positions()
        x[driver, 0] = 0.05 + amp * np.sin(2 * np.pi * (k + 1) / 50)
        sim.set_positions(x, previous=sim.previous_positions())
        sim.step(nper // 50)
        if k >= 150:  # after 3 cycles of transient
            xx = sim.positions()
            rels.append(xx[mc].mean(0) - xx[fa].mean(0))
    drift = np.linalg.norm(np.mean(rels, axis=0) - rel0)
    assert drift < 1e-3 * 0.01, drift
    assert sim.broken_links() == 0


def test_p3_no_cohesion_after_break():
    """Pull two cemented cubes apart until the cement breaks, push them back together hard: no
    link cohere again; with collisions on they only bounce off each other."""
    b, a, c, links = cemented_pair(velocity=0.5, collisions=True)
    sim = b.finalize(dt=5e-5, precision="f64")
    sim.step(400)  # 20 ms at 1 m/s relative: 2 cm apart
    assert sim.broken_links() == len(links)
    assert len(sim.fragments()) == 2
    log = sim.break_log()
    assert len(log) == len(links) and all(e["level"] == 1 for e in log)
    assert all(0 < e["step"] <= 400 for e in log)
    # push back together hard
    v = sim.velocities()
    ma, mc = b.atom_masses(a), b.atom_masses(c)
    v[ma] = (2.0, 0, 0)
    v[mc] = (-2.0, 0, 0)
    sim.set_velocities(v)
    closest = np.inf
    for _ in range(200):
        sim.step(5)
        x = sim.positions()
        closest = min(closest, x[mc, 0].min() - x[ma, 0].max())
        st = sim.link_states()
        assert np.all(st[links] == 1)  # latched for ever
    assert closest < 0.0105  # they did come back within the cement's reach
    x = sim.positions()
    vel = sim.velocities()
    assert vel[mc, 0].mean() - vel[ma, 0].mean() > 0  # separating again: no cohesion
    assert sim.broken_links() == len(links)
    # broken links give no force at all
    t = sim.model.links
    f, _, _ = reference.link_forces(t, x, sim.previous_positions(), sim.dt, sim.link_states())
    assert np.all(f[links] == 0.0)


def test_compression_never_breaks():
    """A mobile cube thrown at 1.8 m/s onto a held one it is cemented to: the cement is crushed
    to about 70 % of d0, never breaks, pushes the cube back with the zone-1 law
    f = kc (d0 - d) - z (d - d(n-1)) / T (measured from the kernel's step), and the cube comes
    back to rest at the rest length (heavily damped cement: no rebound into tension)."""
    b = tc.SceneBuilder(gravity=G0)
    cube = tc.atoms.cube()
    b.add_atom(cube, position=(0, 0, 0), fixed=True)
    top = b.add_atom(cube, position=(0, 0, 0.02), velocity=(0, 0, -1.8))
    z = 10.0
    links = b.cement(tc.Cement(damping=z, **CEM), contact_distance=0.0105)
    assert len(links) == 4
    sim = b.finalize(dt=1e-4, precision="f64")
    t = sim.model.links
    d0, pairs = t.rest[links], t.pairs[links]
    mt = b.atom_masses(top)
    m = b.masses()[mt]
    kc, T = CEM["compression_stiffness"], sim.dt
    lowest, f_deep, vz_min, vz_max = np.inf, None, 0.0, 0.0
    for _ in range(300):
        xp, x0 = sim.previous_positions(), sim.positions()
        sim.step(1)
        x1 = sim.positions()
        assert np.all(sim.link_states()[links] == 0)
        vz = (x1[mt, 2] - x0[mt, 2]).mean() / T
        vz_min, vz_max = min(vz_min, vz), max(vz_max, vz)
        d = np.linalg.norm(x0[pairs[:, 0]] - x0[pairs[:, 1]], axis=1)
        if d.min() < lowest:
            lowest = d.min()
            # the cube's net force (its inner links cancel) against the cement's zone-1 law
            measured = float(np.sum(m * (x1[mt, 2] - 2 * x0[mt, 2] + xp[mt, 2]))) / T ** 2
            dp = np.linalg.norm(xp[pairs[:, 0]] - xp[pairs[:, 1]], axis=1)
            up = np.abs(x0[pairs[:, 0], 2] - x0[pairs[:, 1], 2]) / d  # the links' tilt
            f_deep = (measured, float(np.sum((kc * (d0 - d) - z * (d - dp) / T) * up)))
    assert lowest < 0.72 * d0[0], lowest / d0[0]  # crushed
    measured, law = f_deep
    assert measured > 5.0 and abs(measured - law) < 1e-9 * law, f_deep  # ~10 N pushing up
    assert vz_max > 0  # pushed back up
    sim.step(2000)
    assert np.all(sim.link_states()[links] == 0)
    x = sim.positions()
    d = np.linalg.norm(x[pairs[:, 0]] - x[pairs[:, 1]], axis=1)
    assert np.allclose(d, d0, rtol=1e-3) and np.all(d <= t.dpeak[links])  # back at rest, not pulled apart
    assert sim.broken_links() == 0


def test_region_override_weakens_selected_links():
    b = tc.SceneBuilder(gravity=G0)
    cube = tc.atoms.cube()
    ids = [b.add_atom(cube, position=(0.02 * k, 0, 0)) for k in range(3)]
    weak = tc.Cement(stiffness=50.0)
    links = b.cement(tc.Cement(stiffness=500.0), contact_distance=0.0105,
                     regions=[(tc.Region(box=((0.014, -1, -1), (0.016, 1, 1))), weak)])
    t = b.link_table()
    mid = 0.5 * (b.positions()[t.pairs[links, 0]] + b.positions()[t.pairs[links, 1]])
    first_gap = mid[:, 0] < 0.02
    assert np.all(t.k[links][first_gap] == 50.0) and np.all(t.k[links][~first_gap] == 500.0)
    # by atom ids: only the pair (1, 2)
    b2 = tc.SceneBuilder(gravity=G0)
    ids = [b2.add_atom(cube, position=(0.02 * k, 0, 0)) for k in range(3)]
    l2 = b2.cement(tc.Cement(stiffness=500.0), contact_distance=0.0105, atom_pairs=[(ids[1], ids[2])])
    t2 = b2.link_table()
    at = b2.atom_ids()
    assert len(l2) == 4 and set(at[t2.pairs[l2]].ravel()) == {ids[1], ids[2]}


def test_cement_selected_by_atoms_and_regions_by_atoms():
    """Four cubes in a row (gaps 0-1, 1-2, 2-3): ``cement(atoms=...)`` cements only among the listed
    atoms; ``tc.Region(atoms=...)`` selects the links with both ends in its atoms, or with
    ``any_atom=True`` those with at least one."""
    cube = tc.atoms.cube()

    def row():
        b = tc.SceneBuilder(gravity=G0)
        return b, [b.add_atom(cube, position=(0.02 * k, 0, 0)) for k in range(4)]

    def atom_pairs_of(b, links):
        at = b.atom_ids()[b.link_table().pairs[links]]
        return sorted({(int(min(p)), int(max(p))) for p in at})

    b, ids = row()
    links = b.cement(tc.Cement(stiffness=500.0), contact_distance=0.0105, atoms=[ids[1], ids[2], ids[3]])
    assert len(links) == 8 and atom_pairs_of(b, links) == [(ids[1], ids[2]), (ids[2], ids[3])]

    b, ids = row()
    both = tc.Region(atoms=(ids[1], ids[2]))
    touching = tc.Region(atoms=(ids[3],), any_atom=True)
    links = b.cement(tc.Cement(stiffness=500.0), contact_distance=0.0105,
                     regions=[(both, tc.Cement(stiffness=50.0)), (touching, tc.Cement(stiffness=5.0))])
    t = b.link_table()
    at = b.atom_ids()[t.pairs[links]]
    k_of = {(int(min(p)), int(max(p))): set() for p in at}
    for p, k in zip(at, t.k[links]):
        k_of[(int(min(p)), int(max(p)))].add(float(k))
    assert k_of == {(ids[0], ids[1]): {500.0}, (ids[1], ids[2]): {50.0}, (ids[2], ids[3]): {5.0}}
    with pytest.raises(ValueError, match="unknown atom"):
        row()[0].cement(tc.Cement(stiffness=1.0), contact_distance=0.0105, atoms=[99])


def test_recursive_construction_levels():
    """A breakable block of two cemented cubes (inner cement, level 1) used twice as a component
    of a column, the components cemented together (outer cement, level 2)."""
    block = tc.SceneBuilder(gravity=G0)
    cube = tc.atoms.cube()
    block.add_atom(cube, position=(0, 0, 0))
    block.add_atom(cube, position=(0.02, 0, 0))
    inner = block.cement(tc.Cement(stiffness=800.0), contact_distance=0.0105, level=1)
    assert len(inner) == 4
    col = tc.SceneBuilder(gravity=G0)
    c1 = col.add_assembly(block, position=(0, 0, 0))
    c2 = col.add_assembly(block, position=(0, 0, 0.02))
    outer = col.cement(tc.Cement(stiffness=200.0), contact_distance=0.0105, level=2, between="components")
    t = col.link_table()
    at = col.atom_ids()
    assert len(outer) == 8
    assert np.all(t.level[outer] == 2)
    assert np.count_nonzero((t.type == L.CEMENT) & (t.level == 1)) == 8  # 4 inner per block
    # outer links join different components only
    comp = col.component_ids()
    assert np.all(comp[t.pairs[outer, 0]] != comp[t.pairs[outer, 1]])
    sim = col.finalize(dt=1e-4, precision="f64")
    assert sim.fragments() == [sorted(c1 + c2)]


def brute_components(n, edges):
    adj = {i: set() for i in range(n)}
    for a, b in edges:
        adj[a].add(b)
        adj[b].add(a)
    seen, comps = set(), []
    for s in range(n):
        if s in seen:
            continue
        stack, comp = [s], []
        seen.add(s)
        while stack:
            u = stack.pop()
            comp.append(u)
            for w in adj[u]:
                if w not in seen:
                    seen.add(w)
                    stack.append(w)
        comps.append(sorted(comp))
    return sorted(comps)


@pytest.mark.parametrize("seed", range(20))
def test_fragments_match_brute_force(seed):
    rng = np.random.default_rng(seed)
    n_atoms = int(rng.integers(1, 40))
    per = rng.integers(1, 5, n_atoms)
    atom_of_mass = np.repeat(np.arange(n_atoms), per)
    nm = len(atom_of_mass)
    nl = int(rng.integers(0, 3 * nm + 1))
    pairs = rng.integers(0, nm, (nl, 2)) if nm > 1 else np.zeros((0, 2), np.int64)
    intact = rng.random(len(pairs)) < 0.6
    excl = set(rng.choice(n_atoms, size=int(rng.integers(0, 3)), replace=False).tolist()) if n_atoms > 2 else set()
    got = fragments(atom_of_mass, pairs, intact, excl)
    keep = [a for a in range(n_atoms) if a not in excl]
    idx = {a: k for k, a in enumerate(keep)}
    edges = [(idx[atom_of_mass[p]], idx[atom_of_mass[q]]) for (p, q), ok in zip(pairs, intact)
             if ok and atom_of_mass[p] in idx and atom_of_mass[q] in idx]
    expect = sorted([[keep[k] for k in c] for c in brute_components(len(keep), edges)])
    assert sorted(got) == expect
    lab = connected_components(len(keep), np.array(edges, dtype=np.int64).reshape(-1, 2))
    assert len(set(lab.tolist())) == len(expect)
