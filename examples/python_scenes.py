"""Two scenes built in Python and run with ``tc.run_scene``: a tower of cubes that tips over, and a
torus of cubes dropped on the ground. Each gets every output of ``tcement run`` (frames, MP4,
metrics, summary, plots, trajectory), with the camera that keeps every piece in the picture.

    python examples/python_scenes.py                    # -> renders/tower/, renders/drop/
    python examples/python_scenes.py --stills docs   # also the README pictures (docs/run_tower.png, docs/run_drop.png)

Units: m, kg, s, N/m, N*s/m.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import tcement as tc
from tcement.transforms import rotation_matrix

MESH = 0.02  # the cubes' edge; cubes one mesh apart, so the contact spheres of facing masses touch


def cube():
    return tc.atoms.cube(mesh=MESH, mass=0.01, stiffness=2000.0, damping=0.5, prestress=0.01)


def environment(b, mesh: float = MESH):
    b.enable_collisions(tc.ViscoElasticBuffer(stiffness=5000.0, threshold=mesh, damping=0.2), radius=0.5 * mesh)
    b.add_ground(height=0.0, stiffness=2.0e4, damping=2.0, friction=tc.DryFriction(static=0.6, kinetic=0.5))


def tower(n: int = 8, tilt: float = 0.3):
    """``n`` cubes cemented in a column leaning by ``tilt`` rad, its lowest corner on the ground."""
    b = tc.SceneBuilder(gravity=(0.0, 0.0, -9.81), medium_damping=1e-4)
    R = rotation_matrix((0.0, tilt, 0.0))
    low = min(float((R @ p)[2]) for p in cube().positions)
    for k in range(n):
        b.add_atom(cube(), position=R @ np.array([0.0, 0.0, 2 * MESH * k]) + [0.0, 0.0, 0.5 * MESH - low],
                   rotation=R)
    environment(b)
    b.cement(tc.Cement(stiffness=3000.0, damping=0.2, peak_ratio=1.05, break_ratio=1.15, free_ratio=1.2),
             contact_distance=1.05 * MESH)
    return b


def drop(height: float = 0.4):
    """A torus 33 cm across (its tube 9 cm thick) filled with cemented cubes (72), tilted by 0.5
    rad, released ``height`` m above the ground (a fall that left the old camera's picture)."""
    import trimesh

    b = tc.SceneBuilder(gravity=(0.0, 0.0, -9.81), medium_damping=1e-4)
    ring = trimesh.creation.torus(major_radius=0.12, minor_radius=0.045)
    b.add_mesh(ring, cube(), position=(0.0, 0.0, height), rotation=(0.5, 0.0, 0.0))
    environment(b)
    b.cement(tc.Cement(stiffness=3000.0, damping=0.2, peak_ratio=1.08, break_ratio=1.3, free_ratio=1.35),
             contact_distance=1.05 * MESH)
    return b


def before_after(run: Path, out: Path) -> None:
    """``out``: the first and the last frame of ``run`` side by side."""
    import imageio.v3 as iio

    frames = sorted((run / "frames").glob("frame_*.png"))
    pair = np.concatenate([iio.imread(frames[0]), iio.imread(frames[-1])], axis=1)
    out.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(out, pair)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="renders", help="folder of the two runs (default renders/)")
    ap.add_argument("--stills", metavar="DIR", help="also write DIR/run_tower.png and DIR/run_drop.png (first | last frame)")
    ns = ap.parse_args()
    root = Path(ns.out)
    for name, builder, duration in (("tower", tower(), 1.2), ("drop", drop(), 1.0)):
        s = tc.run_scene(builder, out=root / name, name=name, duration=duration, fps=25, style="solid",
                         resolution=(640, 360), trajectory=True, force=True)
        print(f"{name}: {s['frames']} frames, {s['broken_links']} broken cement links, {s['fragments_final']} "
              f"fragments; {root / name}")
        if ns.stills:
            before_after(root / name, Path(ns.stills) / f"run_{name}.png")


if __name__ == "__main__":
    main()
