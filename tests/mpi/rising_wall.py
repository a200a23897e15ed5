"""Writes a frictional packing whose bottom wall rises into it (tests/mpi, the shared friction
solve's wall memory): bench/mpi_friction_packing.py's NX x NY packing with its bottom row raised
by random amounts up to 4e-3 r0 (seeded) and its bottom wall starting 2e-3 r0 into the lowest
discs and moving up at SPEED, so that the wall's contacts change one particle at a time while no
pair's does: every contact build keeps the pairs and rebuilds the walls' contacts. Both walls
hold with mu 0.5 and the top one slides along +x at 1e-3.

usage: rising_wall.py OUTDIR NX NY SPEED
"""
import math
import random
import sys
from pathlib import Path

out = Path(sys.argv[1])
nx, ny, speed = int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
out.mkdir(parents=True, exist_ok=True)
rng = random.Random(7)
compression, r0, rad = 0.01, 1.0, 0.5
s = (1.0 - compression) * r0
row = s * math.sqrt(3.0) / 2.0
with open(out / "packing.csv", "w") as f:
    f.write("x,y,radius,mass\n")
    for b in range(ny):
        for i in range(nx):
            lift = rng.uniform(0.0, 4e-3) if b == 0 else 0.0
            f.write(f"{i * s + (0.5 * s if b % 2 else 0.0)!r},{b * row + lift!r},{rad!r},1.0\n")
y_top = (ny - 1) * row
overlap = 2.0 * compression * r0 * math.sqrt(3.0) / 2.0  # as bench/mpi_friction_packing.py
(out / "rising_wall.toml").write_text(f"""# A packing with its bottom wall rising into it, written by tests/mpi/rising_wall.py
name = "rising_wall"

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
steps = 60

[[wall]]
name = "bottom"
point = [0.0, {-(rad - 0.002)!r}]
normal = [0.0, 1.0]
velocity = [0.0, {speed!r}]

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
