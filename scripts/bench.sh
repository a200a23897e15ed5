#!/usr/bin/env bash
# The benchmark suite of issue 8 (bench/bench_suite.cpp): builds a portable Release (build-bench/)
# and a -march=native Release (build-bench-native/) and runs the suite in each: bonded lattice,
# sheared frictional packing and fracture at 64k, 256k and 1M particles on one thread, then the 1M
# lattice on 1 and 2 threads; then the consolidation of a gouge (bench/gouge_consolidation.toml),
# where the exact friction solve does most of the work. About 11 minutes on this machine.
# Arguments go to bench_suite, e.g.
#   scripts/bench.sh --sizes 64k --seconds 1
# LSM_BENCH_VARIANTS="portable" (or "native") runs one variant only.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=$(nproc)
variants=${LSM_BENCH_VARIANTS:-"portable native"}
for v in $variants; do
  dir=build-bench; native=OFF
  [ "$v" = native ] && { dir=build-bench-native; native=ON; }
  [ -f $dir/build.ninja ] || cmake -S . -B $dir -G Ninja -DCMAKE_BUILD_TYPE=Release -DLSM_NATIVE=$native \
      -DLSM_BUILD_TESTS=OFF -DLSM_BUILD_PYTHON=OFF >/dev/null
  cmake --build $dir -j "$jobs" --target bench_suite lsm >/dev/null
done
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
for v in $variants; do
  dir=build-bench
  [ "$v" = native ] && dir=build-bench-native
  echo "== bench_suite, $v build =="
  ./$dir/bench_suite "$@"
done
for v in $variants; do
  dir=build-bench
  [ "$v" = native ] && dir=build-bench-native
  out=$(mktemp -d)
  ./$dir/lsm run bench/gouge_consolidation.toml --out "$out" --overwrite --set output.progress=0 >/dev/null
  /usr/bin/python3 - "$out/summary.json" "$v" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
f = s["friction_seconds"]
wall = s["wall_seconds"]
print(f"== gouge consolidation ({sys.argv[2]} build): {s['particles']} particles, {s['steps']} steps in "
      f"{wall:.1f} s: {s['particle_steps_per_second']:.3g} particle-steps/s; friction "
      f"{100 * sum(f.values()) / wall:.0f}% of the time, exact solves {100 * f['exact_solves'] / wall:.0f}%, "
      f"sweeps {100 * f['sweeps'] / wall:.0f}%; {s['friction_sweeps_mean']:.0f} sweeps a solve, "
      f"{s['friction_unconverged']} unconverged")
PY
  rm -rf "$out"
done
