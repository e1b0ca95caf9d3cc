#!/usr/bin/env bash
# The README's commands, run from the checkout in SRC (its own code first on sys.path) into the folder OUT,
# then the SHA-256 of every file they wrote in OUT/hashes.sha (report.json without its timings), so that two
# checkouts' outputs compare with `diff A/hashes.sha B/hashes.sha` (a refactor that keeps behaviour keeps
# every hash; eval.json differs only in its `data` path).
#   usage: benchmarks/readme_outputs.sh SRC OUT   (ENTRY=snippet.cli for a checkout older than the app/ split)
set -u
HERE=$(cd "$(dirname "$0")/.." && pwd)
SRC=$(cd "$1" && pwd); OUT=$2; PY=${PY:-$HERE/.venv/bin/python}
export SNIPPET_THREE=${SNIPPET_THREE:-$HERE/node_modules/three}
rm -rf "$OUT"; mkdir -p "$OUT"; OUT=$(cd "$OUT" && pwd)
cd "$SRC"
S() { echo "+ snippet $*" >> "$OUT/log.txt"; PYTHONPATH="$SRC" "$PY" -c "import sys; from ${ENTRY:-app.cli} import main; sys.exit(main())" "$@" >> "$OUT/log.txt" 2>>"$OUT/err.txt"; echo "rc=$?" >> "$OUT/log.txt"; }
S run --activity "serve food" -o "$OUT/serve-food" --quiet
S run --activity "front desk reception" --seed 3 -o "$OUT/reception" --quiet
S run --activity "cook onion soup" --iterations 1500 -o "$OUT/soup" --quiet
S run --activity "serve food" --scene examples/scenes/restaurant-corner.json -o "$OUT/corner" --quiet
S generate --activity "take orders" --seed 3 -o "$OUT/take-orders-keyframes.json"
S instantiate examples/take-orders.json --spec specs/restaurant.yaml -o "$OUT/take-orders.json" --quiet
S instantiate examples/serve-food.json --spec specs/restaurant.yaml -o "$OUT/serve-food.json" --backend anneal --stages 2 --seed 3 --iterations 3000 --report "$OUT/serve-food-report.json" --quiet
S render "$OUT/take-orders.json" -o "$OUT/take-orders-pictures"
S view "$OUT/take-orders.json" -o "$OUT/take-orders.html"
S export "$OUT/take-orders.json" -o "$OUT/take-orders.glb"
S compile specs/restaurant.yaml
S compile specs/kitchen.yaml --json
S compile specs/restaurant.yaml --keyframes examples/serve-food.json
S data synthetic --venue restaurant --sequences 30 -o "$OUT/my-restaurant.jsonl"
S data stats "$OUT/my-restaurant.jsonl"
S data overcooked -o "$OUT/overcooked.jsonl"
S eval --model generator/models/venues.pt --data "$OUT/my-restaurant.jsonl" --samples 2 --max-keyframes 6 --json "$OUT/eval.json"
S generate --activity nonexistent -o "$OUT/x.json"
S compile /nonexistent.yaml
cd "$OUT"
sed -i -E 's/[0-9]+\.[0-9]+ (s|ms)\b/T \1/g; s#'"$SRC"'#SRC#g' log.txt err.txt
find . -type f ! -name '*.sha' ! -name .snippet-output.json | sort | while read -r f; do  # the manifest holds report.json's hash
  if [ "$(basename "$f")" = report.json ]; then
    "$PY" -c "import json,sys,hashlib; d=json.load(open(sys.argv[1])); d.pop('timings',None); print(hashlib.sha256(json.dumps(d,sort_keys=True).encode()).hexdigest(), sys.argv[1])" "$f"
  else sha256sum "$f"; fi
done > hashes.sha
