"""Fatigue of cement (tcement.fatigue) against its law: S-N line, endurance, Miner's rule, the
cycle counter's hysteresis, and no change at all without fatigue.

Each law test cycles cement links between a fixed mass and a driven one (the driven mass sets
the stretch exactly, so the load fraction of every cycle is known), several links in one scene.
"""

import math

import numpy as np
import pytest

import tcement as tc

D0 = 0.01  # m, rest length of every test link
PEAK = 1.02  # peak_ratio: load fraction f = (d/d0 - 1) / 0.02
FREQ = 10.0  # Hz


def cement(fatigue=None):
    return tc.Cement(stiffness=1000.0, peak_ratio=PEAK, break_ratio=1.03, free_ratio=1.06, fatigue=fatigue)


def stretch(f):
    """Extension (m) of a test link at load fraction f."""
    return f * (PEAK - 1.0) * D0


def add_pair(b, y, motion_of_x0, fatigue):
    """A fixed mass and a driven one along x at height y; the driven one placed where
    ``motion_of_x0`` says (its distance from the fixed one, m) and moved by the motion."""
    x0, motion = motion_of_x0
    a = b.add_mass((0.0, y, 0.0), 1.0, fixed=True)
    c = b.add_mass((x0, y, 0.0), 1.0)
    link = b.add_links([[a, c]], cement(fatigue), rest_lengths=[D0])[0]
    b.drive([c], motion)
    return int(link)


def sine_from_rest(f):
    """Place the driven mass and give it a sinusoid that cycles its link between rest and f."""
    amp = 0.5 * stretch(f)
    return D0 + amp, tc.Sinusoid(amplitude=(amp, 0.0, 0.0), frequency=FREQ)


def cycles_at_break(t_break):
    """Peaks of ``sine_from_rest`` passed by t_break: peak k (1, 2, ...) at (k - 3/4) / FREQ."""
    return math.floor(t_break * FREQ + 0.75)


def test_links_cycled_from_rest_fail_after_the_s_n_cycles():
    law = tc.Fatigue(exponent=4.0, endurance=0.2)
    fracs = (0.45, 0.65, 0.75, 0.9)  # N = 39.1, 11.4, 5.1, 1.7 (none an integer)
    b = tc.SceneBuilder(gravity=(0, 0, 0))
    links = [add_pair(b, 0.1 * k, sine_from_rest(f), law) for k, f in enumerate(fracs)]
    steps_per_cycle = 200
    sim = b.finalize(dt=1.0 / (FREQ * steps_per_cycle), execution="serial", threads=1)
    n_law = law.cycles_to_failure(np.array(fracs))
    sim.step(int((n_law.max() + 2) * steps_per_cycle))
    log = {r["link"]: r for r in sim.break_log()}
    for l, f, n in zip(links, fracs, n_law):
        assert l in log, f"f = {f}: no break after {n + 2:.1f} cycles (law N = {n:.2f})"
        assert log[l]["cause"] == "fatigue"
        k = cycles_at_break(log[l]["t"])
        # the cycle that takes the damage to 1 is the ceil(N)-th: within one cycle of N
        assert k == math.ceil(n), f"f = {f}: broke after {k} cycles, law N = {n:.3f}"
    assert np.all(sim.damages()[links] == 1.0)


def test_below_the_endurance_a_link_survives_ten_thousand_cycles():
    law = tc.Fatigue(exponent=4.0, endurance=0.3)
    b = tc.SceneBuilder(gravity=(0, 0, 0))
    below = add_pair(b, 0.0, sine_from_rest(0.29), law)
    above = add_pair(b, 0.1, sine_from_rest(0.5), tc.Fatigue(exponent=12.0, endurance=0.3))
    steps_per_cycle = 16
    sim = b.finalize(dt=1.0 / (FREQ * steps_per_cycle), execution="serial", threads=1)
    sim.step(10_000 * steps_per_cycle)
    dmg = sim.damages()
    assert dmg[below] == 0.0 and sim.link_states()[below] == 0
    # the same counter above the endurance: N(0.5) = (2/7)^-12 ~ 3.4e6 cycles, so ~3e-3 now
    expect = 10_000 * float(tc.Fatigue(exponent=12.0, endurance=0.3).damage_per_cycle(0.5))
    assert dmg[above] == pytest.approx(expect, rel=0.01)


def triangle(levels, cycles):
    """Samples motion of a triangle wave from rest: ``cycles[k]`` cycles up to load fraction
    ``levels[k]``, one cycle per 1/FREQ s (peaks exactly at sample times)."""
    times, x = [0.0], [0.0]
    t = 0.0
    for f, n in zip(levels, cycles):
        for _ in range(n):
            times += [t + 0.5 / FREQ, t + 1.0 / FREQ]
            x += [stretch(f), 0.0]
            t += 1.0 / FREQ
    return D0, tc.Samples(times=times, displacements=[(v, 0.0, 0.0) for v in x])


@pytest.mark.parametrize("order", ["high-low", "low-high"])
def test_two_blocks_of_cycles_fail_where_miners_rule_says(order):
    law = tc.Fatigue(exponent=3.0, endurance=0.1)
    hi, lo = 0.8, 0.5
    n_hi, n_lo = (float(v) for v in law.cycles_to_failure(np.array([hi, lo])))
    levels = (hi, lo) if order == "high-low" else (lo, hi)
    n_first = [n_hi, n_lo][0 if order == "high-low" else 1]
    n_second = [n_hi, n_lo][1 if order == "high-low" else 0]
    first = int(0.6 * n_first)  # cycles of the first block: 60 % of its life
    # Miner: first/N1 + rest/N2 = 1
    expect = first + math.ceil((1.0 - first / n_first) * n_second - 1e-9)
    b = tc.SceneBuilder(gravity=(0, 0, 0))
    link = add_pair(b, 0.0, triangle(levels, (first, 2 * int(n_second) + 4)), law)
    steps_per_cycle = 100
    sim = b.finalize(dt=1.0 / (FREQ * steps_per_cycle), execution="serial", threads=1)
    sim.step((first + 2 * int(n_second) + 4) * steps_per_cycle)
    log = sim.break_log()
    assert log and log[0]["cause"] == "fatigue"
    k = math.ceil(log[0]["t"] * FREQ - 0.5)  # peak k at (k - 1/2) / FREQ
    assert abs(k - expect) <= 1, f"{order}: broke at cycle {k}, Miner says {expect}"
    assert k == expect


def test_wiggles_under_the_hysteresis_never_count():
    """A link held at f = 0.6 that jitters by 0.01 in four steps (under the hysteresis 0.02)
    counts no cycle in a thousand periods; a jitter of 0.05 counts one small cycle per period,
    worth the difference of the law across it (not a cycle from rest to its peak)."""
    law = tc.Fatigue(exponent=2.0, endurance=0.1, hysteresis=0.02)
    b = tc.SceneBuilder(gravity=(0, 0, 0))
    steps_per_cycle = 4
    dt = 1e-4
    freq = 1.0 / (steps_per_cycle * dt)
    quiet = add_pair(b, 0.0, (D0 + stretch(0.6), tc.Sinusoid(amplitude=(stretch(0.005), 0, 0), frequency=freq)),
                     law)  # 0.595 .. 0.605
    loud = add_pair(b, 0.1, (D0 + stretch(0.6), tc.Sinusoid(amplitude=(stretch(0.025), 0, 0), frequency=freq)),
                    law)  # 0.575 .. 0.625
    sim = b.finalize(dt=dt, execution="serial", threads=1)
    sim.step(10 * steps_per_cycle)
    phi = law.damage_per_cycle
    # peaks and valleys of the sampled sine; the first rise from 0.6 counts from the valley 0
    per_cycle = float(phi(0.625) - phi(0.575))
    expect = 9 * per_cycle + float(phi(0.625))
    assert sim.damages()[loud] == pytest.approx(expect, rel=0.02)
    assert expect < 1.0 < 10 * float(phi(0.625))  # cycles from rest to 0.625 would have broken it
    sim.step(990 * steps_per_cycle)
    assert sim.damages()[quiet] == 0.0


def test_a_stretch_past_free_is_the_overload_break_of_today():
    """f >= 1: the link breaks at the step it reaches d_free, as without fatigue."""
    steps = {}
    for name, law in (("plain", None), ("fatigue", tc.Fatigue(exponent=4.0, endurance=0.2))):
        b = tc.SceneBuilder(gravity=(0, 0, 0))
        amp = 0.5 * 0.07 * D0  # d from d0 up to 1.07 d0, past d_free = 1.06 d0
        add_pair(b, 0.0, (D0 + amp, tc.Sinusoid(amplitude=(amp, 0, 0), frequency=FREQ)), law)
        sim = b.finalize(dt=1.0 / (FREQ * 400), execution="serial", threads=1)
        sim.step(400)
        log = sim.break_log()
        steps[name] = (log[0]["step"], log[0]["cause"])
        sim.close()
    assert steps["plain"] == (steps["fatigue"][0], "overload")
    assert steps["fatigue"][1] == "overload"


def cantilever(fatigue):
    """A cube cemented to the side of a held cube, released under gravity: it swings on its
    cement, loaded in cycles well under the peak."""
    from tcement import atoms

    b = tc.SceneBuilder()
    cube = atoms.catalog()["cube"](mesh=0.01, mass=0.01, stiffness=2000.0, damping=0.05, prestress=0.01)
    b.add_atom(cube, position=(0.0, 0.0, 0.02), fixed=True)
    b.add_atom(cube, position=(0.0105, 0.0, 0.02))
    b.cement(tc.Cement(stiffness=2000.0, damping=0.01, peak_ratio=1.5, break_ratio=1.6, free_ratio=1.7,
                       fatigue=fatigue), contact_distance=0.011)
    return b.finalize(dt=1e-4, execution="serial", threads=1)


def test_without_fatigue_nothing_changes():
    """Fatigue changes no force while a link's damage is under 1: with a law that never reaches
    it, the run is bit for bit the run without fatigue (whose model compiles fatigue out)."""
    plain = cantilever(None)
    assert not plain.model.has_fatigue
    assert plain.state.link_damage.shape == (2, 1)
    plain.step(600)
    x_plain = plain.positions()
    tired = cantilever(tc.Fatigue(exponent=4.0, endurance=0.0, hysteresis=0.01))
    assert tired.model.has_fatigue
    tired.step(600)
    dmg = tired.damages()[tired.cement_mask()]
    assert dmg.max() > 0.01  # the counter ran (the swing loads the cement)
    assert dmg.max() < 1.0
    assert np.array_equal(tired.positions(), x_plain)
    assert np.array_equal(plain.damages(), np.zeros(plain.link_count))


def test_a_snapshot_carries_the_damage_and_the_cycle_counter():
    """get_state/set_state (checkpoints, --resume) continue a tiring run bit for bit: the
    damage and the counter's valley, peak and direction are part of the state."""
    law = tc.Fatigue(exponent=4.0, endurance=0.0, hysteresis=0.01)
    a = cantilever(law)
    a.step(250)  # mid-swing: the counter holds a running peak
    snap = a.get_state()
    a.step(350)
    b = cantilever(law)
    b.set_state(snap)
    b.step(350)
    assert np.array_equal(a.positions(), b.positions())
    assert np.array_equal(a.damages(), b.damages()) and a.damages().max() > 0.01
    c = cantilever(law)  # without the counter's fields the continuation differs
    partial = {k: v for k, v in snap.items()}
    partial["link_cycle"] = np.zeros_like(snap["link_cycle"])
    c.set_state(partial)
    c.step(350)
    assert not np.array_equal(a.damages(), c.damages())


def test_cement_set_on_a_running_tiring_scene_keeps_the_counters_of_its_step():
    """Simulation.cement between two steps rebuilds the state: the old links' damage and cycle
    counter stay those of the step it was set at (the buffer of step n stays step n's), also
    after an odd number of steps, where the new state's buffers are the other way round."""
    law = tc.Fatigue(exponent=4.0, endurance=0.0, hysteresis=0.01)
    sim = cantilever(law)
    sim.step(251)  # odd: the current buffer is 1; mid-swing, so the two buffers differ
    before = sim.get_state()
    b = before["cur"] % 2
    assert b == 1 and not np.array_equal(before["link_cycle"][0], before["link_cycle"][1])
    nl = sim.model.nl
    new = sim.cement(tc.Cement(stiffness=2000.0, damping=0.01, peak_ratio=1.5, break_ratio=1.6, free_ratio=1.7,
                               fatigue=law), contact_distance=0.016)  # the pairs a little further apart
    assert len(new) > 0 and sim.model.nl == nl + len(new)
    after = sim.get_state()
    a = after["cur"] % 2
    for name in ("link_damage", "link_cycle"):
        np.testing.assert_array_equal(after[name][a, :nl], before[name][b, :nl], err_msg=name)
        np.testing.assert_array_equal(after[name][1 - a, :nl], before[name][1 - b, :nl], err_msg=name)
    sim.close()


def test_a_reused_slot_tires_and_shakes_as_new_fields_do():
    """A closed tiring scene on a shaking table leaves its fields and kernels for the next scene
    of its shape (tcement.slots): that scene, with another law, another shake and another time
    step, reads its own values (fatigue law, motion table, dt) and gives the bits of new fields;
    a shake of another kind (a table of samples) is another shape and gets new fields."""
    from tcement import slots

    def scene(law, shake, dt=1e-4):
        b = tc.SceneBuilder(gravity=(0, 0, -9.81))
        cube = tc.atoms.cube(mesh=0.01, mass=0.01, stiffness=5000.0, damping=0.1)
        low = b.add_atom(cube, position=(0.0, 0.0, 0.0))
        b.add_atom(cube, position=(0.0, 0.0, 0.02))
        b.cement(tc.Cement(stiffness=1000.0, damping=0.02, peak_ratio=1.05, break_ratio=1.1, free_ratio=1.2,
                           fatigue=law), contact_distance=0.0105)
        b.add_ground(stiffness=2e4, damping=5.0, radius=0.0)
        b.fasten(b.atom_masses(low))
        b.shake(shake)
        return b.finalize(dt=dt, execution="serial", threads=1)

    def run(law, shake, dt=1e-4):
        sim = scene(law, shake, dt)
        sim.step(int(round(0.12 / dt)))
        out = (sim.get_state(), sim.break_log(), sim.damages(), sim.execution["kernels"])
        sim.close()
        return out

    slots.clear()
    mild = (tc.Fatigue(exponent=1.5, endurance=0.3), tc.Sinusoid(amplitude=(0.001, 0, 0), frequency=10.0))
    hard = (tc.Fatigue(exponent=1.5, endurance=0.05), tc.Sinusoid(amplitude=(0.002, 0, 0), frequency=15.0, ramp=0.02))
    run(*mild)
    reused = run(*hard, dt=8e-5)
    slots.clear()
    fresh = run(*hard, dt=8e-5)
    assert reused[3] == "reused" and fresh[3] == "compiled"
    assert fresh[1] and {b["cause"] for b in fresh[1]} == {"fatigue"}  # the hard shake wears the joint out
    assert reused[1] == fresh[1]
    assert np.array_equal(reused[2], fresh[2])
    for k, v in fresh[0].items():
        assert np.array_equal(np.asarray(reused[0][k]), np.asarray(v)), k
    table = tc.Samples(times=(0.0, 0.03, 0.06), displacements=((0, 0, 0), (0.002, 0, 0), (0, 0, 0)))
    assert run(mild[0], table)[3] == "compiled"


def test_the_s_n_tool_measures_the_law_and_draws_it(tmp_path):
    """python -m tcement.fatigue_sn's measure: the cycles each driven link lasted are the law's
    ceil(N), a link under the endurance outlasts the run (inf), and the plot is written."""
    from tcement.fatigue_sn import plot_sn, sn_experiment

    law = tc.Fatigue(exponent=4.0, endurance=0.25)
    fr = np.array([0.2, 0.6, 0.9])  # N = inf, 21.1, 1.8
    meas = sn_experiment(law, fr, steps_per_cycle=20, max_cycles=60, precision="f64")
    assert meas[0] == np.inf
    assert list(meas[1:]) == [math.ceil(n) for n in law.cycles_to_failure(fr[1:])]
    out = plot_sn(law, fr, meas, tmp_path / "sn.png", runout=60)
    assert out.stat().st_size > 10_000
