#!/bin/sh
# The friction solve's cost counted in instructions (issue 3), which a loaded or wandering VM does
# not change as it changes wall time: bench_friction's sheared packing (NX x NY, default 256 x 256)
# under valgrind's callgrind, counting only inside Simulation::step, once for STEPS and once for
# 2 x STEPS timed steps of each run (friction, frictionless); the difference over STEPS is the
# instructions of one step, without the warm-up and the checkpoint's load. Prints them per step,
# per contact and their ratio (the wall-time cost bench_friction prints follows it within ~10%).
# The friction run resumes STATE (written on first use by a plain bench_friction run).
#   scripts/friction_instructions.sh
#   STEPS=2 NX=128 NY=128 scripts/friction_instructions.sh
set -eu
cd "$(dirname "$0")/.."
BENCH=${BENCH:-./build/bench_friction}
NX=${NX:-256}
NY=${NY:-256}
STEPS=${STEPS:-4}
STATE=${STATE:-/tmp/lsm-friction-state-${NX}x${NY}.ckpt}
command -v valgrind > /dev/null || { echo "friction_instructions.sh: needs valgrind (apt-get install valgrind)" >&2; exit 1; }
[ -x "$BENCH" ] || { echo "friction_instructions.sh: no $BENCH (build first: ./scripts/setup.sh build)" >&2; exit 1; }
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT
[ -f "$STATE" ] || "$BENCH" --nx "$NX" --ny "$NY" --state "$STATE" --warmup 160 --steps 1 > /dev/null
# count ONLY N: the instructions inside Simulation::step over the run
count() {
  valgrind --tool=callgrind --collect-atstart=no "--toggle-collect=lsm::Simulation::step(bool, bool)" \
    --callgrind-out-file="$OUT/cg.$1.$2" "$BENCH" --nx "$NX" --ny "$NY" --state "$STATE" --warmup 160 \
    --steps "$2" --only "$1" > "$OUT/log.$1.$2" 2>&1
  sed -n 's/^==[0-9]*== Collected : \([0-9]*\)$/\1/p' "$OUT/log.$1.$2"
}
f1=$(count friction "$STEPS"); f2=$(count friction $((2 * STEPS)))
l1=$(count frictionless "$STEPS"); l2=$(count frictionless $((2 * STEPS)))
contacts=$(sed -n 's/^  contacts  *\([0-9]*\) pairs (of [0-9]* listed) + \([0-9]*\) wall.*/\1 \2/p' "$OUT/log.friction.$STEPS" | head -1)
/usr/bin/python3 - "$f1" "$f2" "$l1" "$l2" "$STEPS" $contacts <<'EOF'
import sys
f1, f2, l1, l2, steps, pairs, walls = (int(a) for a in sys.argv[1:8])
f, l, n = (f2 - f1) / steps, (l2 - l1) / steps, pairs + walls
print(f"friction_instructions: {n} contacts; a step {f / 1e6:.1f} M instructions with friction "
      f"({f / n:.0f} a contact, {(f - l) / n / 2:.0f} a contact and kick for the friction), "
      f"{l / 1e6:.1f} M frictionless ({l / n:.0f} a contact); cost {f / l:.2f}x (target <= 3x)")
EOF
