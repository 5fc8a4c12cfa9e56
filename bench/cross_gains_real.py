#!/usr/bin/env python3
r"""Is it the law or the gains, behind the real loop? (docs/fair_comparison.md, "The cross-gain
check on the real loop").

    .venv/bin/python bench/cross_gains_real.py [--seeds 11,12,13] [--trials 384] [--samples N]

For each seed S and each source law G of ffc and fbc: ffc and fbc both run with G's tuned design
``config/tuning/fair_real_best/seed<S>_<T>/<G>.yaml`` on the fair comparison's held-out arms
behind its real loop (``config/tuning/cross_gains_real.yaml``), and the reference idc (the study
gains) on the same arms, for the chatter term. Prints per (S, G): the ratio ffc / fbc of the mean
steady E_p (summed over the joints) with a paired bootstrap 95 % interval, P(ffc better), the
arms that chatter for each (mean steady |delta tau| above 16x the reference idc's on the same
arm), and ffc / fbc in the tuning objective (penalties included) with its interval. With the same
gains, a law that is better on both kinds of design is better by itself; one that is better only
with its own design owes it to the search.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
import yaml

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
sys.path.insert(0, HERE)

from fair_comparison import _ci, _pairs, chatter_count, objective_ratio, ratio_stats  # noqa: E402

from ridc_control.sweep import parse_spec, run_sweep  # noqa: E402
from ridc_control.tune_spec import load_tune_spec  # noqa: E402

ROOT = Path(HERE).parent
TEMPLATE = ROOT / "config" / "tuning" / "cross_gains_real.yaml"


def _sweep(scenario, laws, samples, workers):
    """The template's sweep with ``scenario`` (a path relative to config/tuning) and ``laws``."""
    raw = yaml.safe_load(TEMPLATE.read_text())
    raw.update(scenario=str(scenario), laws=list(laws))
    spec = parse_spec(raw, samples=samples, spec_path=TEMPLATE)
    rows, _values, info = run_sweep(spec, workers=workers)
    return rows, info


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="11,12,13")
    ap.add_argument("--trials", type=int, default=384, help="the designs' budget (seed<S>_<T>)")
    ap.add_argument("--samples", type=int, help="held-out arms (default: the spec's 1000)")
    ap.add_argument("--workers", type=int)
    args = ap.parse_args(argv)
    obj = load_tune_spec(ROOT / "config" / "tuning" / "fair_real.yaml").objective
    t0, cpu0 = time.perf_counter(), time.process_time()
    ref_rows, _ = _sweep("../study.yaml", ["idc"], args.samples, args.workers)
    ref = {r["sample"]: r for r in ref_rows}
    rng, rng_obj = np.random.default_rng(2026), np.random.default_rng(2027)
    print("| seed | design of | mean E_p ffc / fbc (rad²) | ratio [95 % CI] | P(ffc better) | "
          "chatter ffc / fbc | objective ffc / fbc | objective ratio [95 % CI] |")
    print("|---|---|---|---|---|---|---|---|")
    for seed in (int(s) for s in args.seeds.split(",")):
        for source in ("ffc", "fbc"):
            design = f"fair_real_best/seed{seed}_{args.trials}/{source}.yaml"
            rows, _ = _sweep(design, ["ffc", "fbc"], args.samples, args.workers)
            pairs, by = _pairs(rows, "ffc", "fbc")
            by["ref"] = ref
            s = ratio_stats(list(pairs.values()), rng)
            ch = {law: chatter_count(by, law, "ref") for law in ("ffc", "fbc")}
            o = objective_ratio(pairs, ref, obj, rng_obj)
            print(f"| {seed} | {source} | {s['mean_a']:.3g} / {s['mean_b']:.3g} | "
                  f"{_ci(s, 'ratio_of_means')} | {s['p_a_better']:.3f} | {ch['ffc'][0]} / "
                  f"{ch['fbc'][0]} of {ch['fbc'][1]} | {o['mean_a']:.4g} / {o['mean_b']:.4g} | "
                  f"{_ci(o, 'ratio_of_means')} |", flush=True)
    print(f"\n{time.perf_counter() - t0:.0f} s wall, {time.process_time() - cpu0:.0f} s CPU in "
          "this process (the sweeps' workers are other processes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
