"""Two settings of one solver knob compared without the machine's drift: every stage solved twice in one process.

The machine's speed drifts by up to 1.4x within an hour, more than most changes to the solver's speed, so two whole
runs one after the other compare the machine as much as the code. Here a dinner service (``benchmarks/dinner_service``)
is instantiated once, and each stage of each solve runs twice, once with the module attribute ``--knob`` at each of
the two ``--values`` (in alternating order from stage to stage), from the same generator state and with the stage's
cached move structures dropped before each run. The two runs must give the same parameters and iterations (asserted:
the knob is one that changes no result), and the pipeline goes on from the first value's. Prints the CPU seconds of
each stage kind (coarse, fine) under each value. Measures; asserts nothing but that the two results are equal.

    python benchmarks/stage_ab.py --tables 10 --keyframes 40 --knob solver.colliders._SPARSE --values 3 1e18

(the near (pair, state) entries alone where at most a third are near, against the near pairs in every state).
"""

from __future__ import annotations

import argparse
import collections
import copy
import importlib
import os
import sys
import tempfile
import time
from pathlib import Path

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # one core
    os.environ.setdefault(_name, "1")

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402
from dinner_service import dinner_service, dinner_spec  # noqa: E402

from constraints.compiler import compile_constraints  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tables", type=int, default=10)
    parser.add_argument("--keyframes", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--knob", default="solver.colliders._SPARSE", help="module.attribute to set")
    parser.add_argument("--values", nargs=2, type=float, default=[3.0, 1e18])
    args = parser.parse_args(argv)

    from solver import backends, beside, pipeline

    beside.BESIDE = False  # every stage's work in this process, so that its CPU seconds are all of it
    module_name, attribute = args.knob.rsplit(".", 1)
    module = importlib.import_module(module_name)
    first, second = args.values
    seconds: dict = collections.defaultdict(float)
    stages = collections.Counter()
    minimize = backends.SimulatedAnnealing.minimize

    def twice(self, problem, stage, *, rng, **kwargs):
        order = (first, second) if stages[stage] % 2 == 0 else (second, first)
        stages[stage] += 1
        runs = {}
        for value in order:
            setattr(module, attribute, value)
            generator = copy.deepcopy(rng)
            problem.__dict__.pop("_local_cache", None)  # each run builds its own move structures
            started = time.process_time()
            result = minimize(self, problem, stage, rng=generator, **kwargs)
            seconds[stage, value] += time.process_time() - started
            runs[value] = result, generator
        (a, generator), (b, _) = runs[first], runs[second]
        assert np.array_equal(a.x, b.x) and a.nit == b.nit, "the two values gave different results"
        rng.bit_generator.state = generator.bit_generator.state
        setattr(module, attribute, first)
        return a

    backends.SimulatedAnnealing.minimize = twice
    snippet = dinner_service(args.tables, args.keyframes)
    with tempfile.TemporaryDirectory() as folder:
        compiled = compile_constraints(dinner_spec(args.tables, folder), snippet.keyframes)
        result = pipeline.instantiate(compiled, seed=args.seed)
    print(f"{args.tables} tables x {args.keyframes} keyframes, seed {args.seed}: {result.satisfied}/{result.total} "
          f"met, {sum(s.nit for s in result.stages)} iterations")
    for stage in sorted(stages):
        print(f"{stage} ({stages[stage]} stages): {args.knob} = {first:g}: {seconds[stage, first]:.2f} CPU s; "
              f"= {second:g}: {seconds[stage, second]:.2f} CPU s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
