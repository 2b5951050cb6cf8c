#!/usr/bin/env bash
# Farm benchmark (issue 17): frames per second of a 100-frame 720x301 sequence rendered by one
# `relit render --frames` process, then through Slurm as 1 array task and as 2 array tasks
# (`relit farm submit`), on a single-node cluster of this machine (scripts/slurm.sh).
#
#   bash bench/farm.sh [BUILD_DIR]        # default build/; needs root and slurm-wlm + munge
#
# The sequence: the demo baked once at 720x301 (1 spp, bake's default; AO off) and linked to 100 per-frame
# names (each frame still reads and uploads its cache, as a moving camera needs), 50 omni lights
# with keyed positions and intensities (as bench/src/sequence.rs), PNG outputs. Farm figures
# are frames over the wall time from `relit farm submit` to the last task's end (`relit farm
# status --wait`), so they include Slurm's scheduling and each task's device start; `relit farm
# report` prints the span the tasks' own summaries give, without the queueing. Figures only;
# RELIT_BENCH_FARM_FRAMES=N shrinks the sequence. The device is whatever `relit` picks (lavapipe
# on the development machines: the summary names it).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="$(cd "${1:-$root/build}" && pwd)"
relit="$build/bin/relit"
frames="${RELIT_BENCH_FARM_FRAMES:-100}"
last=$((1000 + frames))
work="$(mktemp -d /tmp/relit-bench-farm.XXXXXX)"
chmod 755 "$work"  # munged (the munge user) must reach its socket in there
cluster="$work/slurm"
cleanup() {
  bash "$root/scripts/slurm.sh" stop "$cluster" >/dev/null 2>&1 || true
  rm -rf "$work"
}
trap cleanup EXIT

bash "$root/scripts/slurm.sh" start "$cluster" >/dev/null
export SLURM_CONF="$cluster/slurm.conf" RELIT_FARM_DIR="$work/records"

"$relit" bake --quiet --scene demo --res 720x301 --ao-samples 0 --out "$work/base.exr"
for f in $(seq 1001 "$last"); do ln -s "$work/base.exr" "$work/shot.$f.exr"; done
python3 - "$work/anim.json" "$last" <<'EOF'
import json, math, sys
path, end = sys.argv[1], int(sys.argv[2])
lights = []
for i in range(50):
    a = i * 0.37
    interp = "linear" if i % 2 == 0 else "smooth"
    lights.append({"name": f"l{i}", "type": "omni", "falloff": 2,
                   "position": {"keys": [[1001, [3 * math.cos(a), 2, 1 + 2 * math.sin(a)]],
                                         [end, [3 * math.cos(a + 1), 2.5, 1 + 2 * math.sin(a + 1)]]],
                                "interp": interp},
                   "intensity": {"keys": [[1001, 1], [end, 3]], "interp": interp}})
json.dump({"relit_rig": 1, "lights": lights}, open(path, "w"))
EOF

now() { date +%s.%N; }
fps() { python3 -c "import sys; print(f'{int(sys.argv[1]) / (float(sys.argv[3]) - float(sys.argv[2])):.2f}')" "$frames" "$1" "$2"; }
args=(--cache "$work/shot.####.exr" --rig "$work/anim.json")

# The single process runs before and after the farm runs: the machines are shared, and the two
# figures bracket the load the farm runs saw.
single() {
  rm -rf "$work/single" && mkdir -p "$work/single"
  local t0 t1
  t0="$(now)"
  "$relit" render --frames "1001-$last" "${args[@]}" --out "$work/single/shot.####.png" | tail -2
  t1="$(now)"
  echo "bench farm: single process ($1): $frames frames, $(fps "$t0" "$t1") frames/s"
}
single first

for tasks in 1 2; do
  mkdir -p "$work/farm$tasks"
  chunk=$(( (frames + tasks - 1) / tasks ))
  t0="$(now)"
  job="$("$relit" farm submit --frames "1001-$last" --chunk "$chunk" "${args[@]}" --out "$work/farm$tasks/shot.####.png" | tail -1)"
  "$relit" farm status "$job" --wait >/dev/null
  t1="$(now)"
  echo "bench farm: Slurm, $tasks tasks of $chunk: $frames frames, $(fps "$t0" "$t1") frames/s (submit to last task's end)"
  "$relit" farm report "$job" | sed 's/^/  /'
done
single last
