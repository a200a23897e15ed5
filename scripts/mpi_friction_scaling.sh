#!/bin/sh
# Strong scaling of friction on N ranks (issue 9): bench_friction's sheared frictional packing
# (bench/mpi_friction_packing.py; NX x NY, default 256 x 256 = 65,536 particles), warmed up on
# one rank for WARMUP steps (default 50: the first solves start from rest and take most sweeps)
# into a checkpoint, then resumed for WARMUP more steps on each rank count of RANKS (default
# "1 2"). Prints the resumed run's wall time per step (summary.json), the speed-up over the first
# rank count, the load average, and checks that every file of each run (energy.csv, contacts.csv,
# the checkpoint's particle states, summary figures) is the first run's.
#   scripts/mpi_friction_scaling.sh
set -eu
cd "$(dirname "$0")/.."
LSM=${LSM:-./build/lsm}
RANKS=${RANKS:-"1 2"}
NX=${NX:-256}
NY=${NY:-256}
WARMUP=${WARMUP:-50}
OUT=${OUT:-/tmp/lsm-mpi-friction-$$}
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
export OMPI_MCA_mpi_yield_when_idle=${YIELD:-1}  # as scripts/mpi_scaling.sh
/usr/bin/python3 bench/mpi_friction_packing.py "$OUT/scenario" "$NX" "$NY"
"$LSM" run "$OUT/scenario/mpi_friction.toml" -o "$OUT/warm" --threads 1 \
  --set time.steps="$WARMUP" --set output.checkpoint_interval="$WARMUP" > "$OUT/warm.log" 2>&1 ||
  { cat "$OUT/warm.log"; exit 1; }
base=""
for np in $RANKS; do
  cp -r "$OUT/warm" "$OUT/np$np"
  mpirun --oversubscribe --bind-to none -np "$np" "$LSM" resume "$OUT/np$np" --steps "$WARMUP" --threads 1 \
    > "$OUT/np$np.log" 2>&1 || { cat "$OUT/np$np.log"; exit 1; }
  load=$(uptime | sed 's/.*load average: //')
  /usr/bin/python3 - "$OUT" "$np" "$load" "${base:-$np}" <<'PY'
import json, sys
sys.path.insert(0, "tests/mpi")
from run_equivalence import compare
out, np, load, base = sys.argv[1], int(sys.argv[2]), sys.argv[3], int(sys.argv[4])
s = json.load(open(f"{out}/np{np}/summary.json"))
per = s["wall_seconds"] / (s["steps"] // 2)
line = (f"[ figures ] mpi friction {np} rank(s): {s['particles']} particles, {s['steps'] // 2} steps after "
        f"{s['steps'] // 2} of warm-up, {1e3 * per:.1f} ms per step, {s['friction_sweeps_mean']:.1f} sweeps per solve over the run")
if np != base:
    b = json.load(open(f"{out}/np{base}/summary.json"))
    line += f", {b['wall_seconds'] / s['wall_seconds']:.2f}x over {base} rank"
print(line + f" (load average {load})")
if np != base:
    from pathlib import Path
    compare(Path(f"{out}/np{base}"), Path(f"{out}/np{np}"), f"{np} ranks against {base}")
PY
  grep "lsm: mpi:" "$OUT/np$np.log" || true
  base=${base:-$np}
done
rm -rf "$OUT"
