#!/usr/bin/env python3
r"""Design selection on validation arms, for the fair comparison (docs/fair_comparison.md,
"Choosing the design on validation arms").

    .venv/bin/python bench/fair_selection.py runs/fair768-s11 [--top 8] [--validation 128] \
        [--validation-seed 511] [--json out.json]

A study's best training trial is the one ridc-tune keeps. With a tail-dominated objective and
few training arms, its top trials can differ little on the training arms and much elsewhere.
This script takes each law's ``--top`` best complete trials of the run directory's study, runs
them on ``--validation`` arms drawn from the same distribution with their own seed (default
500 + the study's seed: neither training nor held-out arms), keeps the one with the lowest
tuning objective there (the chatter term against the reference idc on the same arms), and runs
the kept designs and the reference idc on the spec's held-out arms. Prints the candidates'
training and validation objectives and the held-out objective of the kept designs.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from ridc_control.executor import Executor  # noqa: E402
from ridc_control.sweep import draw_samples, run_chunk  # noqa: E402
from ridc_control.tune import (candidate_params, reference_rows, storage_url,  # noqa: E402
                               trial_objective)
from ridc_control.tune_heldout import heldout_configs, heldout_objective, run_heldout  # noqa: E402
from ridc_control.tune_spec import load_tune_spec  # noqa: E402


def top_trials(run, law, k):
    """The ``k`` complete trials of ``law``'s study with the lowest training objective."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.load_study(study_name=law, storage=storage_url(run))
    done = [t for t in study.get_trials(deepcopy=False) if t.value is not None]
    return sorted(done, key=lambda t: (t.value, t.number))[:k]


def select(run, top, n_val, val_seed, executor, spec_file):
    """({law: kept trial}, {law: [(trial, training objective, validation objective,
    chattering validation arms)]}, the spec)."""
    doc = json.loads((Path(run) / "summary.json").read_text())["spec"]
    spec = load_tune_spec(spec_file, seed=doc["seed"], samples=doc["samples"],
                          trials=doc["trials"])
    seed = doc["seed"] + 500 if val_seed is None else val_seed
    if seed in (spec.seed, spec.heldout["seed"]):
        raise SystemExit(f"fair_selection.py: validation seed {seed} is the training or the "
                         "held-out seed")
    arms = draw_samples(replace(spec.train, samples=n_val, seed=seed))
    refs = reference_rows(spec, arms, executor)   # the chatter reference (not cached: no out)
    tasks, owners = [], []
    for law in spec.laws:
        for t in top_trials(run, law, top):
            tasks.append((law, candidate_params(spec, law, t.params), arms, spec.duration))
            owners.append((law, t))
    outs = executor.map(run_chunk, tasks)
    table, kept = {}, {}
    for (law, t), rows in zip(owners, outs):
        value, attrs = trial_objective(rows, spec.objective, refs)
        table.setdefault(law, []).append((t, t.value, value, attrs["chattering_arms"]))
    for law, cands in table.items():
        kept[law] = min(cands, key=lambda c: (c[2], c[1], c[0].number))[0]
    return kept, table, spec, seed


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a ridc-tune run directory of the fair comparison")
    ap.add_argument("--top", type=int, default=8, help="candidates per law (default 8)")
    ap.add_argument("--validation", type=int, default=128, help="validation arms (default 128)")
    ap.add_argument("--validation-seed", type=int,
                    help="seed of the validation arms (default 500 + the study's seed)")
    ap.add_argument("--spec", default="config/tuning/fair_real.yaml",
                    help="the spec the run directory was tuned with")
    ap.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    ap.add_argument("--json", type=Path, help="write the tables and held-out objectives here")
    args = ap.parse_args(argv)
    executor = Executor(workers=args.workers)
    try:
        t0 = time.perf_counter()
        kept, table, spec, seed = select(args.run, args.top, args.validation,
                                         args.validation_seed, executor, args.spec)
        print(f"## {args.run}: the {args.top} best training trials of each law on "
              f"{args.validation} validation arms (seed {seed}; {time.perf_counter() - t0:.0f} s)"
              "\n\n| law | trial | training objective | validation objective | chattering "
              "validation arms | kept |\n|---|---|---|---|---|---|")
        for law, cands in table.items():
            for t, train, val, chat in cands:
                mark = "yes" if t.number == kept[law].number else ""
                print(f"| {law} | {t.number} | {train:.5g} | {val:.5g} | {chat} | {mark} |")
        configs = heldout_configs(spec, {law: t.params for law, t in kept.items()},
                                  compare_base=False)
        _hs, rows, _values, info = run_heldout(spec, configs, executor)
        objective = heldout_objective(spec, rows)
    finally:
        executor.close()
    print(f"\n## Held-out objective of the kept designs ({spec.heldout['samples']} arms, seed "
          f"{spec.heldout['seed']}; {info['heldout_wall_time_s']:.0f} s)\n\n| design | trial | "
          "objective | chattering arms |\n|---|---|---|---|")
    for label, o in objective.items():
        law = label.partition("_")[0]
        trial = kept[law].number if label.endswith("_tuned") else "-"
        print(f"| {label} | {trial} | {o['value']:.4g} | {o['chattering_arms']} / {o['arms']} |")
    if args.json:
        args.json.write_text(json.dumps({
            "validation_seed": seed, "kept": {law: t.number for law, t in kept.items()},
            "candidates": {law: [{"trial": t.number, "training": tr, "validation": v,
                                  "chattering": c} for t, tr, v, c in cands]
                           for law, cands in table.items()},
            "heldout_objective": {k: v["value"] for k, v in objective.items()}}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
