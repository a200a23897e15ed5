#!/bin/sh
# Strong scaling of friction on N ranks (issue 9): bench_friction's sheared frictional packing
# (bench/mpi_friction_packing.py; NX x NY, default 256 x 256 = 65,536 particles), warmed up on
# one rank for WARMUP steps (default 50: the first solves start from rest and take most sweeps)
# into a checkpoint, then resumed on each rank count of RANKS (default "1 2") twice, for 9 and for
# WARMUP - 1 steps (no checkpoint falls in either): the time per step is the difference of their
# wall times (summary.json) over the difference of their steps, which leaves out what a run does
# once (reading the checkpoint, the first neighbour and contact builds, the last sample). Prints
# it, the speed-up over the first rank count, the load average, and checks that every file of
# each longer run (energy.csv, contacts.csv, summary figures) is the first rank count's. REPEAT
# (default 3) rounds of all rank counts in turn, then each count's median speed-up over the
# rounds (a VM's core speed wanders from minute to minute: one pair says little).
#   scripts/mpi_friction_scaling.sh
#   REPEAT=1 scripts/mpi_friction_scaling.sh
set -eu
cd "$(dirname "$0")/.."
LSM=${LSM:-./build/lsm}
RANKS=${RANKS:-"1 2"}
NX=${NX:-256}
NY=${NY:-256}
WARMUP=${WARMUP:-50}
REPEAT=${REPEAT:-3}
OUT=${OUT:-/tmp/lsm-mpi-friction-$$}
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
export OMPI_MCA_mpi_yield_when_idle=${YIELD:-1}  # as scripts/mpi_scaling.sh
SHORT=9
LONG=$((WARMUP - 1))
/usr/bin/python3 bench/mpi_friction_packing.py "$OUT/scenario" "$NX" "$NY"
"$LSM" run "$OUT/scenario/mpi_friction.toml" -o "$OUT/warm" --threads 1 \
  --set time.steps="$WARMUP" --set output.checkpoint_interval="$WARMUP" > "$OUT/warm.log" 2>&1 ||
  { cat "$OUT/warm.log"; exit 1; }
for round in $(seq "$REPEAT"); do
base=""
for np in $RANKS; do
  for steps in $SHORT $LONG; do
    rm -rf "$OUT/np$np-$steps"
    cp -r "$OUT/warm" "$OUT/np$np-$steps"
    mpirun --oversubscribe --bind-to none -np "$np" "$LSM" resume "$OUT/np$np-$steps" --steps "$steps" --threads 1 \
      > "$OUT/np$np-$steps.log" 2>&1 || { cat "$OUT/np$np-$steps.log"; exit 1; }
  done
  load=$(uptime | sed 's/.*load average: //')
  /usr/bin/python3 - "$OUT" "$np" "$load" "${base:-$np}" "$SHORT" "$LONG" "$round" <<'PY'
import json, sys
sys.path.insert(0, "tests/mpi")
from run_equivalence import compare
out, np, load, base, short, long, rnd = sys.argv[1], int(sys.argv[2]), sys.argv[3], int(sys.argv[4]), int(sys.argv[5]), int(sys.argv[6]), sys.argv[7]
def per_step(n):
    a = json.load(open(f"{out}/np{n}-{short}/summary.json"))
    b = json.load(open(f"{out}/np{n}-{long}/summary.json"))
    return (b["wall_seconds"] - a["wall_seconds"]) / (long - short), b
per, s = per_step(np)
line = (f"[ figures ] round {rnd}: mpi friction {np} rank(s): {s['particles']} particles, steps {short} to {long} after "
        f"{s['steps'] - long} of warm-up, {1e3 * per:.2f} ms per step")
if np != base:
    up = per_step(base)[0] / per
    line += f", {up:.2f}x over {base} rank"
    with open(f"{out}/speedups.txt", "a") as f:
        f.write(f"{np} {up}\n")
print(line + f" (load average {load})")
if np != base:
    from pathlib import Path
    compare(Path(f"{out}/np{base}-{long}"), Path(f"{out}/np{np}-{long}"), f"{np} ranks against {base}")
PY
  grep "lsm: mpi:" "$OUT/np$np-$LONG.log" || true
  base=${base:-$np}
done
done
if [ -f "$OUT/speedups.txt" ]; then
  /usr/bin/python3 scripts/median_speedups.py "$OUT/speedups.txt" "mpi friction"
fi
rm -rf "$OUT"
