#!/bin/sh
# The full safety benchmark, split by scenario so that each part finishes (and is cached)
# on its own; rerun to resume. Writes benchmarks/results/safety.md at the end, and the
# final design's table on the tuning seeds 0-99 (cache/partial-designs.md); the simple
# baseline on SIMPLE_SEEDS (default 200) held-out seeds, in cache/partial-simple.md.
#   nohup nice -n 5 sh benchmarks/run_safety.sh > benchmarks/cache/run_safety.log 2>&1 &
set -e
cd "$(dirname "$0")"
PY=${PY:-../.venv/bin/python}
SEEDS=${SEEDS:-1000}
FRONTIER=${FRONTIER:-50}
for s in default circle waypoints cluttered figure8_discs; do
  $PY bench_safety.py --controllers cec gpi --scenarios $s --seeds $SEEDS --frontier-seeds 0 --out cache/partial-$s.md
done
$PY bench_safety.py --controllers cec --seeds $SEEDS --frontier-seeds $FRONTIER --out cache/partial-frontier.md
$PY safety_designs.py --designs reaction --seeds 100 > cache/partial-designs.md
$PY bench_safety.py --controllers simple --seeds $SEEDS --simple-seeds ${SIMPLE_SEEDS:-200} --frontier-seeds 0 --out cache/partial-simple.md
$PY bench_safety.py --seeds $SEEDS --simple-seeds ${SIMPLE_SEEDS:-200} --frontier-seeds $FRONTIER
# course2026: GPI with the file's [controller.gpi] settings (safety_runs.file_options); CEC, with
# its route, on the issue's seeds and on fresh ones
$PY bench_safety.py --controllers gpi --scenarios course2026 --seeds $SEEDS --frontier-seeds 0 --out results/safety_course2026_gpi.md
$PY bench_safety.py --controllers cec --scenarios course2026 --seeds $SEEDS --frontier-seeds 0 --out results/safety_course2026_cec.md
$PY bench_safety.py --controllers cec --scenarios course2026 --seeds $SEEDS --seed-start 3000 --frontier-seeds 0 --out results/safety_course2026_cec_3000.md
$PY bench_safety.py --controllers cec --scenarios course2026 --seeds $SEEDS --seed-start 5000 --frontier-seeds 0 --out results/safety_course2026_cec_5000.md
