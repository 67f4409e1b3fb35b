"""The GPU code path on ``arch=vulkan`` (here Mesa's lavapipe: Vulkan on the CPU): the solver's
parallel kernels, with the contact grid rebuilt by guarded parallel loops, must give the CPU's
answers. Each case runs in its own process (switching Taichi's arch destroys every field of the
process). Skipped, with the reason, where no Vulkan device exists."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from tcement.render.vulkan import rendering_available

ROOT = Path(__file__).resolve().parents[1]
OK, WHY = rendering_available()
pytestmark = pytest.mark.skipif(not OK, reason=WHY)

OSCILLATOR = textwrap.dedent("""
    import json, sys
    import numpy as np
    import tcement as tc
    arch = sys.argv[1]
    b = tc.SceneBuilder(gravity=(0.0, 0.0, 0.0))
    a = b.add_mass((0.0, 0.0, 0.0), mass=0.1, fixed=True)
    m = b.add_mass((0.11, 0.0, 0.0), mass=0.1)
    b.add_link(a, m, tc.ViscoElastic(stiffness=100.0, damping=0.01), rest_length=0.1)
    sim = b.finalize(dt=1e-3, precision="f32", arch=arch)
    xs = []
    for _ in range(40):
        sim.step(25)
        xs.append(float(sim.positions()[m, 0]))
    print("RESULT " + json.dumps({"x": xs, "execution": sim.execution["mode"]}))
""")


def _run(args, timeout=600):
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    p = subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=ROOT, env=env, timeout=timeout)
    assert p.returncode == 0, p.stderr[-2000:]
    return p


def test_oscillator_on_vulkan_matches_the_cpu_and_the_closed_form():
    res = {}
    for arch in ("cpu", "vulkan"):
        out = _run(["-c", OSCILLATOR, arch]).stdout
        line = [ln for ln in out.splitlines() if ln.startswith("RESULT ")][-1]
        res[arch] = json.loads(line[len("RESULT "):])
    assert res["vulkan"]["execution"] == "parallel"  # GPU loops never run serially
    cpu, gpu = np.array(res["cpu"]["x"]), np.array(res["vulkan"]["x"])
    # two f32 compilers (LLVM and SPIR-V through lavapipe): the same motion to round-off
    assert np.max(np.abs(cpu - gpu)) < 2e-5
    # and the damped oscillator's closed form (w^2 = k/m, zeta = z / (2 sqrt(k m)))
    k, mass, z = 100.0, 0.1, 0.01
    w0 = np.sqrt(k / mass)
    zeta = z / (2 * np.sqrt(k * mass))
    t = 1e-3 * 25 * np.arange(1, 41)
    wd = w0 * np.sqrt(1 - zeta ** 2)
    exact = 0.1 + 0.01 * np.exp(-zeta * w0 * t) * (np.cos(wd * t) + zeta / np.sqrt(1 - zeta ** 2) * np.sin(wd * t))
    assert np.max(np.abs(gpu - exact)) < 2e-4  # O((wT)^2) phase error of position Verlet over 1 s


def test_medium_column_on_vulkan_breaks_in_three_like_the_cpu(tmp_path):
    """The paper's medium column (fig. 7) on the GPU path: contacts, ground, friction, cement."""
    out = tmp_path / "vk"
    _run(["-m", "tcement.cli", "run", "configs/column_breaks_in_three.yaml", "--arch", "vulkan", "--no-video",
          "--out", str(out), "--quiet", "--set", "output.plots=false"], timeout=900)
    s = json.loads((out / "summary.json").read_text())
    assert s["arch"] == "vulkan" and s["execution"]["mode"] == "parallel"
    assert s["fragments_after_impact"] == 3
    assert s["fragments_final"] == 3
    assert s["fragment_sizes_final"] == [3, 3, 1]
    # the CPU's numbers for this config (54 broken links, bob touching at 0.2859 s, the same in f32
    # and f64 since the summed form of Verlet): the two
    # compilers' f32 round-off may move a link or two, not the impact
    assert abs(s["broken_links"] - 54) <= 3
    assert abs(s["t_impact"] - 0.2859) < 1e-3
    assert s["grid"]["grid_rebuilds"] > 0  # the guarded parallel rebuild ran on the device
