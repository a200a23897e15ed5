"""Writes the frictional packing of bench_friction as a scenario for `lsm run` under mpirun (issue 9,
strong scaling of friction on N ranks; scripts/mpi_friction_scaling.sh runs it).

usage: mpi_friction_packing.py OUTDIR [NX NY] [--rising SPEED]

OUTDIR/packing.csv and OUTDIR/mpi_friction.toml: bench_friction's defaults (its packing_config): an
NX x NY (default 256 x 256) triangular packing of unbonded discs of radius r0/2 at spacing 0.99 r0
(every neighbour pair overlaps by 0.01 r0), periodic in x, between two walls that overlap their
rows by the amount balancing the packing's stress; the top wall slides along +x at 1e-3; mu 0.5
for the particles and the walls, viscosity 0.05, dt 0.2.

--rising SPEED (ctest mpi_rising_wall_resume_np2_np1): the bottom row raised by random amounts up
to 4e-3 r0 (seeded), the bottom wall starting 2e-3 r0 into the lowest discs and moving up at
SPEED, so that the wall's contacts change one particle at a time while no pair's does.
"""
import argparse
import math
import random
from pathlib import Path

ap = argparse.ArgumentParser()
ap.add_argument("out")
ap.add_argument("size", nargs="*", type=int, default=[256, 256])
ap.add_argument("--rising", type=float, default=None)
args = ap.parse_args()
out = Path(args.out)
nx, ny = args.size if len(args.size) == 2 else (256, 256)
rng = random.Random(7)
out.mkdir(parents=True, exist_ok=True)
compression, r0, rad = 0.01, 1.0, 0.5
s = (1.0 - compression) * r0
row = s * math.sqrt(3.0) / 2.0
with open(out / "packing.csv", "w") as f:
    f.write("x,y,radius,mass\n")
    for b in range(ny):
        for i in range(nx):
            lift = rng.uniform(0.0, 4e-3) if args.rising is not None and b == 0 else 0.0
            f.write(f"{i * s + (0.5 * s if b % 2 else 0.0)!r},{b * row + lift!r},{rad!r},1.0\n")
y_top = (ny - 1) * row
overlap = 2.0 * compression * r0 * math.sqrt(3.0) / 2.0  # k C r0 sin 60 from each of two neighbours
bottom = f"point = [0.0, {-(rad - overlap)!r}]\nnormal = [0.0, 1.0]"
if args.rising is not None:
    bottom = f"point = [0.0, {-(rad - 0.002)!r}]\nnormal = [0.0, 1.0]\nvelocity = [0.0, {args.rising!r}]"
(out / "mpi_friction.toml").write_text(f"""# bench_friction's sheared frictional packing ({nx} x {ny}), written by bench/mpi_friction_packing.py
name = "mpi_scaling_friction"

[import]
file = "packing.csv"

[boundary]
x = "periodic"
box = [{-0.25 * s!r}, {-r0!r}, {-0.25 * s + nx * s!r}, {y_top + r0!r}]

[friction]
mu = 0.5

[viscosity]
nu = 0.05

[time]
dt = 0.2
steps = 50

[[wall]]
name = "bottom"
{bottom}

[[wall]]
name = "top"
point = [0.0, {y_top + (rad - overlap)!r}]
normal = [0.0, -1.0]
velocity = [0.001, 0.0]

[output]
energy_interval = 100000
checkpoint_interval = 100000
progress = 0.0
""")
