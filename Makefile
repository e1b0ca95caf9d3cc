# Every install step of the project lives here: `make run` and `make test` work on a fresh machine.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip
STAMP := $(VENV)/.installed

.PHONY: install browser run test lint fuzz bench blender bench-blender shots bench-formats bench-constraints bench-solver bench-generator bench-play bench-plausibility bench-spec-size bench-batch bench-bodies data models eval venues clean bench-run bench-scale seeds uncaused bench-timeline

install: $(STAMP)

SUDO := $(if $(filter 0,$(shell id -u)),,sudo)

$(STAMP): pyproject.toml package.json package-lock.json
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip
	# the CPU build of torch that lies on disk, before the project's own range could pull a CUDA build
	$(PIP) install --quiet torch==2.13.0
	$(PIP) install --quiet -e '.[dev,data,ray]'
	$(PIP) install --quiet --no-deps overcooked-ai==1.1.0
	# three.js for the browser viewer, the Khronos glTF validator for the tests (package-lock.json pins both)
	npm ci --silent --no-audit --no-fund
	touch $(STAMP)

# Debian's chromium and its driver: the browser viewer's tests run in it headless.
browser:
	@command -v chromium >/dev/null && command -v chromedriver >/dev/null || \
	  ($(SUDO) apt-get update -q && $(SUDO) apt-get install -y -q chromium chromium-driver)

# The main job (README, "Using it"): generate "serve food", instantiate it in the restaurant, write every file.
run: $(STAMP)
	$(VENV)/bin/snippet run --activity "serve food" -o out/serve-food --force

lint: $(STAMP)
	$(VENV)/bin/ruff check .

test: lint browser
	$(PY) -m pytest

# Hostile input, faults and load (README, "Hostile input"): every case of tests/test_hostile.py with the long
# hypothesis runs and the play server at 50/100/200 clients; results in benchmarks/results/fuzz.json.
fuzz: $(STAMP)
	$(PY) benchmarks/fuzz.py

bench: bench-constraints bench-solver bench-generator bench-play bench-plausibility bench-spec-size

bench-constraints: $(STAMP)
	$(PY) benchmarks/bench_constraints.py

bench-solver: $(STAMP)
	$(PY) benchmarks/bench_solver.py

bench-generator: $(STAMP)
	$(PY) benchmarks/bench_generator.py

# the independent check over generated snippets (8 labels x 10 seeds), the reference problems and crowded scenes
bench-plausibility: $(STAMP)
	$(PY) benchmarks/bench_plausibility.py

# loading and checking a generated spec of 10 to 400 node categories and 30 edge categories
bench-spec-size: $(STAMP)
	$(PY) benchmarks/bench_spec_size.py

# the main job (`make run`'s snippet) from the shell, wall and CPU per phase, and the start-up of --help, compile
# and refusals of bad input (median of 5); BASELINE=main also measures that revision, alternately, and compares
# the files byte for byte; results in benchmarks/results/run.json
bench-run: $(STAMP)
	$(PY) benchmarks/bench_run.py $(if $(BASELINE),--baseline $(BASELINE)) $(if $(REPEATS),--repeats $(REPEATS))

# when each of `snippet run`'s three processes is busy with what, for make run's snippet (one run; prints a table per
# process, nested steps indented; results in benchmarks/results/timeline.json)
bench-timeline: $(STAMP)
	$(PY) benchmarks/timeline_run.py --json benchmarks/results/timeline.json

# snippets per hour of `snippet batch` (dataset-only and complete, 1 and 2 workers, process pool and Ray), Ray's
# overhead per task, the projection for 100,000 snippets; results in benchmarks/results/batch.json
bench-batch: $(STAMP)
	$(PY) benchmarks/bench_batch.py

# the exported bodies measured from the .glb (pelvis on the seat, feet on the floor, no sliding, the hand at the
# held item) over 7 labels x 2 seeds, and make run's export time and size; results in benchmarks/results/bodies.json
bench-bodies: $(STAMP)
	$(PY) benchmarks/bench_bodies.py

# instantiation against instances (10 -> 100) and keyframes (5 -> 40) on dinner services, with fitted exponents;
# results in benchmarks/results/scale.json, the plot in docs/images/scale.png (README, "Scaling")
bench-scale: $(STAMP)
	$(PY) benchmarks/bench_scale.py

# 20 scripted interactive sessions of 21 keyframes per label (needs the training data: make data)
PLAY_LABELS ?= "cook onion soup"
bench-play: $(STAMP)
	$(PY) benchmarks/bench_play.py --labels $(PLAY_LABELS) --sessions 20 --steps 20

# The two example venues written from the docs alone (examples/venues/NOTES.md): each one's data from its
# script, then its model (20 epochs, about 2 and 3.5 minutes on one thread of the shared 2-core machine).
venues: $(STAMP)
	mkdir -p data
	$(PY) examples/venues/make_data.py --venue clinic -o data/venue-clinic.jsonl
	$(PY) examples/venues/make_data.py --venue bar -o data/venue-bar.jsonl
	OMP_NUM_THREADS=1 $(VENV)/bin/snippet train --data data/venue-clinic.jsonl --out examples/venues/models/clinic.pt --epochs 20 --quiet
	OMP_NUM_THREADS=1 $(VENV)/bin/snippet train --data data/venue-bar.jsonl --out examples/venues/models/bar.pt --epochs 20 --quiet

# Training datasets (README, "Training data"): one line per dataset, each written whole or not at all.
data: $(STAMP)
	$(VENV)/bin/snippet data overcooked -o data/overcooked-human.jsonl
	$(VENV)/bin/snippet data synthetic --venue all -o data/synthetic.jsonl
	$(if $(MOMA),$(VENV)/bin/snippet data moma $(MOMA) -o data/moma.jsonl,@echo "data/moma.jsonl: skipped (MOMA is not downloadable here; make data MOMA=path/to/anns.json)")

# The default generators shipped in generator/models (README, "Generator"): real Overcooked play, and the
# synthetic venue activities. Each checkpoint records its command, data hash and loss history.
# Epoch budgets as the shipped files were trained (training was measured on a shared, loaded machine).
KITCHEN_EPOCHS ?= 8
VENUES_EPOCHS ?= 8
ABLATION_EPOCHS ?= 8
models: $(STAMP) data
	$(VENV)/bin/snippet train --data data/overcooked-human.jsonl --out generator/models/kitchen.pt \
	  --epochs $(KITCHEN_EPOCHS)
	$(VENV)/bin/snippet train --data data/synthetic.jsonl --out generator/models/venues.pt --epochs $(VENUES_EPOCHS)

# The evaluation of issue 5 (README, "Generator"): each model against the Markov baseline and its own
# ablation without the temporal module (trained here into data/, not shipped).
eval: $(STAMP)
	test -f data/kitchen-no-temporal.pt || $(VENV)/bin/snippet train --no-temporal --epochs $(ABLATION_EPOCHS) \
	  --data data/overcooked-human.jsonl --out data/kitchen-no-temporal.pt
	$(VENV)/bin/snippet eval --model generator/models/kitchen.pt --ablation data/kitchen-no-temporal.pt \
	  --data data/overcooked-human.jsonl --json benchmarks/results/eval-kitchen.json
	$(VENV)/bin/snippet eval --model generator/models/venues.pt --data data/synthetic.jsonl \
	  --json benchmarks/results/eval-venues.json

# export times and file sizes of `make run`'s snippet (glb, page, BVH, USD); results in benchmarks/results/formats.json
bench-formats: $(STAMP)
	test -f out/serve-food/snippet.json || $(VENV)/bin/snippet run --activity "serve food" -o out/serve-food --force --quiet
	$(PY) benchmarks/bench_formats.py out/serve-food

# The README's screenshots of the 3D page: `make run`'s snippet.html in headless Chromium at three times
shots: $(STAMP) browser
	test -f out/serve-food/snippet.html || $(VENV)/bin/snippet run --activity "serve food" -o out/serve-food --force --quiet
	$(PY) benchmarks/viewer_shots.py out/serve-food

# Blender as a user opens the files (README, "Blender"): Blender's own Python module `bpy` from PyPI, in a venv of its
# own (.venv-blender: bpy pins its own numpy and is ~1.5 GB installed), then benchmarks/blender_check.py imports
# `make run`'s .glb (and .usda) there: armatures, actions, frame range, and three rendered frames for the README.
BLENDER_VENV ?= .venv-blender
# the newest bpy with a wheel for Python 3.11 (`pip download bpy` for cp311 picks it; bpy 5 needs Python 3.13)
BPY_VERSION ?= 4.5.18
BLENDER_STAMP := $(BLENDER_VENV)/.installed-$(BPY_VERSION)
blender: $(BLENDER_STAMP)

$(BLENDER_STAMP):
	$(PYTHON) -m venv $(BLENDER_VENV)
	$(BLENDER_VENV)/bin/python -m pip install --quiet --upgrade pip
	$(BLENDER_VENV)/bin/python -m pip install --quiet bpy==$(BPY_VERSION)
	touch $@

BLENDER_OUT ?= out/serve-food
bench-blender: $(STAMP) $(BLENDER_STAMP)
	test -f $(BLENDER_OUT)/snippet.glb -a -f $(BLENDER_OUT)/snippet.usda || \
	  $(VENV)/bin/snippet run --activity "serve food" --formats default,usd -o $(BLENDER_OUT) --force --quiet
	$(BLENDER_VENV)/bin/python benchmarks/blender_check.py $(BLENDER_OUT)

# Is the temporal module worth it (issue 16)? Seeds 0-2 of the model and of its no-temporal ablation on both
# datasets (checkpoints in data/seeds/, not shipped), test NLL and GED of each: benchmarks/results/seeds-*.json.
seeds: $(STAMP) data
	OMP_NUM_THREADS=1 $(PY) benchmarks/seed_study.py --data data/overcooked-human.jsonl --name kitchen
	OMP_NUM_THREADS=1 $(PY) benchmarks/seed_study.py --data data/synthetic.jsonl --name venues

# Which items seed 1 of the venues model adds without cause alone, and why (issue 16): the seed study's venues
# checkpoints in data/seeds/ (make seeds), their draws traced decision by decision: benchmarks/results/uncaused-seed1.json.
uncaused: $(STAMP) data
	OMP_NUM_THREADS=1 $(PY) benchmarks/uncaused_study.py --data data/synthetic.jsonl --models data/seeds

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis build *.egg-info
