#!/usr/bin/env python3
r"""The fair comparison's statistics over several ``ridc-tune`` run directories
(docs/fair_comparison.md).

    .venv/bin/python bench/fair_comparison.py runs/fair-real-s11 runs/fair-real-s12 \
        runs/fair-real-s13 [--heldout heldout] [--json out.json]

Each directory is one seed of the same spec (``ridc-tune config/tuning/fair_real.yaml --seed S
--out DIR``); every seed's held-out arms are the same (the spec's ``heldout.seed``). Prints:

* the best-so-far plateau of every law and seed: the best objective after 1/4, 1/2, 3/4 and all
  of the trials, and ``ridc_control.tune.plateau``'s verdict (the last half improved it by at most
  2 %);
* seed agreement: each law's tuned design's objective on the held-out arms (the tuning objective,
  chatter term against the reference idc included), per seed, and the spread max / min - 1;
* ffc against fbc per seed on the held-out arms: the ratio of the mean steady E_p (summed over
  the joints) with a paired bootstrap 95 % interval, the median per-arm ratio with its interval,
  P(ffc better) with a Wilson interval, and how many arms chatter for each;
* what decides it: the same ratio split by the sensor delay and by the arm's largest realized
  gain D^-1 D^ (``gain_max``);
* ffc against fbc in the tuning objective (penalties included) with a paired bootstrap interval.

``--tracked N``: re-runs the first N held-out arms of each directory with the tracked designs
``config/tuning/fair_real_best/seed<S>/<law>.yaml`` (``seed<S>_<M>arms`` for M training arms
per trial, ``_<T>`` added for a study resumed to T trials; under the spec's
``uncertainty.set``) and says whether their rows equal the
directory's, bit for bit.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from ridc_control.smoothness import CHATTER_FACTOR, row_chatter_ratio  # noqa: E402
from ridc_control.sweep_report import load_runs, wilson  # noqa: E402
from ridc_control.tune import arm_objective, plateau, storage_url  # noqa: E402

LAWS = ("ffc", "fbc", "afc", "idc")
RESAMPLES = 4000
GAIN_BINS = (0.0, 0.7, 1.0, math.inf)


def plateau_rows(run):
    """Per law: best objective at 1/4, 1/2, 3/4 and all trials, and the plateau verdict."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    out = {}
    for law in LAWS:
        try:
            study = optuna.load_study(study_name=law, storage=storage_url(run))
        except KeyError:
            continue
        trials = sorted(study.get_trials(deepcopy=False), key=lambda t: t.number)
        best, curve = math.inf, []
        for t in trials:
            if t.value is not None:
                best = min(best, t.value)
            curve.append(best)
        n = len(curve)
        marks = {f"{q}/4": curve[max(0, q * n // 4 - 1)] for q in (1, 2, 3, 4)} if n else {}
        pruned = sum(t.state.name == "PRUNED" for t in trials)
        out[law] = {"trials": n, "pruned": pruned, "best_at": marks, **plateau(study)}
    return out


def _pairs(rows, a, b):
    """{sample: (row a, row b)} of the held-out rows of configs a and b."""
    by = {}
    for r in rows:
        by.setdefault(r["law"], {})[r["sample"]] = r
    return {i: (by[a][i], by[b][i]) for i in sorted(by.get(a, {})) if i in by.get(b, {})}, by


def _ep(r):
    return math.inf if r["diverged"] else r["E_p_steady_1"] + r["E_p_steady_2"]


def ratio_stats(pairs, rng):
    """Ratio of mean E_p (a / b) with a paired bootstrap interval, the median per-arm ratio
    with its interval, P(a better) with a Wilson interval, over the arms where neither
    diverged (divergences counted apart)."""
    ea = np.array([_ep(p[0]) for p in pairs])
    eb = np.array([_ep(p[1]) for p in pairs])
    ok = np.isfinite(ea) & np.isfinite(eb)
    a, b = ea[ok], eb[ok]
    n = a.size
    if n == 0:
        return {"arms": 0}
    idx = rng.integers(0, n, size=(RESAMPLES, n))
    means = a[idx].mean(axis=1) / b[idx].mean(axis=1)
    r = a / b
    meds = np.median(r[idx], axis=1)
    k = int(np.sum(a < b))
    return {"arms": int(n), "diverged_a": int(np.sum(~np.isfinite(ea))),
            "diverged_b": int(np.sum(~np.isfinite(eb))),
            "mean_a": float(a.mean()), "mean_b": float(b.mean()),
            "ratio_of_means": float(a.mean() / b.mean()),
            "ratio_of_means_ci95": [float(x) for x in np.percentile(means, [2.5, 97.5])],
            "median_ratio": float(np.median(r)),
            "median_ratio_ci95": [float(x) for x in np.percentile(meds, [2.5, 97.5])],
            "p_a_better": k / n, "p_a_better_ci95": list(wilson(k, n))}


def chatter_count(by, label, ref):
    """(arms chattering, arms compared) of config ``label`` against the reference idc."""
    ratios = [row_chatter_ratio(r, by[ref][i]) for i, r in by[label].items() if i in by[ref]]
    ratios = [x for x in ratios if math.isfinite(x)]
    return sum(x > CHATTER_FACTOR for x in ratios), len(ratios)


def chatter_by_counts(by, values, ref):
    """{config: {encoder counts: (arms chattering, arms)}} of the tuned ffc and fbc."""
    out = {}
    for label in ("ffc_tuned", "fbc_tuned"):
        groups = {}
        for i, r in by[label].items():
            x = row_chatter_ratio(r, by[ref][i])
            if math.isfinite(x):
                g = groups.setdefault(int(values[i]["plant.sensor.counts"]), [0, 0])
                g[0] += x > CHATTER_FACTOR
                g[1] += 1
        out[label] = {c: tuple(g) for c, g in sorted(groups.items())}
    return out


def split_stats(pairs, values, rng, smooth=None):
    """ratio_stats of the arms grouped by sensor delay and by gain_max bin, and of the arms in
    ``smooth`` (where neither chatters)."""
    out = {}
    if smooth is not None:
        out["neither chatters"] = ratio_stats([p for i, p in pairs.items() if i in smooth], rng)
    for d in (0, 1, 2):
        sel = [p for i, p in pairs.items() if values[i].get("plant.sensor.delay") == d]
        out[f"delay {d}"] = ratio_stats(sel, rng)
    for lo, hi in zip(GAIN_BINS[:-1], GAIN_BINS[1:]):
        sel = [p for p in pairs.values() if lo <= p[0]["gain_max"] < hi]
        out[f"gain_max in [{lo:g}, {hi:g})"] = ratio_stats(sel, rng)
    return out


def objective_ratio(pairs, ref_rows, obj, rng):
    """The tuning objective's ratio a / b (the mean arm cost, chatter and saturation penalties
    included, the chatter against the reference idc's row on the same arm) with a paired
    bootstrap 95 % interval; ``pairs``: {sample: (row a, row b)}, ``ref_rows``: {sample: row}."""
    ca = np.array([arm_objective(a, obj, ref_rows[i])[0] for i, (a, _) in pairs.items()])
    cb = np.array([arm_objective(b, obj, ref_rows[i])[0] for i, (_, b) in pairs.items()])
    idx = rng.integers(0, ca.size, size=(RESAMPLES, ca.size))
    boot = ca[idx].mean(axis=1) / cb[idx].mean(axis=1)
    return {"arms": int(ca.size), "mean_a": float(ca.mean()), "mean_b": float(cb.mean()),
            "ratio_of_means": float(ca.mean() / cb.mean()),
            "ratio_of_means_ci95": [float(x) for x in np.percentile(boot, [2.5, 97.5])]}


def _ci(s, key, fmt=".3g"):
    lo, hi = s[f"{key}_ci95"]
    return f"{s[key]:{fmt}} [{lo:{fmt}}, {hi:{fmt}}]"


def report(runs, heldout, spec_file="config/tuning/fair_real.yaml"):
    from ridc_control.tune_spec import load_tune_spec

    rng = np.random.default_rng(2026)
    rng_objective = np.random.default_rng(2027)   # its own stream: the tables above keep theirs
    obj = load_tune_spec(spec_file).objective
    doc = {"plateau": {}, "heldout_objective": {}, "ffc_vs_fbc": {}, "split": {}, "chatter": {}}
    print("## Best-so-far plateau (objective, rad²)\n")
    print("| seed dir | law | trials (pruned) | best at 1/4 | 1/2 | 3/4 | all | last half "
          "improved | converged |\n|---|---|---|---|---|---|---|---|---|")
    for run in runs:
        pr = plateau_rows(run)
        doc["plateau"][str(run)] = pr
        for law, e in pr.items():
            m = e["best_at"]
            imp = e.get("improvement", math.nan)
            print(f"| {Path(run).name} | {law} | {e['trials']} ({e['pruned']}) | "
                  + " | ".join(f"{m[k]:.4g}" for k in ("1/4", "2/4", "3/4", "4/4"))
                  + f" | {100 * imp:.1f} % | {e['converged']} |")
    if heldout is None:
        return doc
    print(f"\n## Held-out objective of each seed's tuned design ({heldout}/summary.json)\n")
    print("| law | " + " | ".join(Path(r).name for r in runs) + " | spread max/min - 1 |")
    print("|---|" + "---|" * (len(runs) + 1))
    for law in LAWS:
        vals = []
        for run in runs:
            s = json.loads((Path(run) / heldout / "summary.json").read_text())
            vals.append(s["objective"].get(f"{law}_tuned", {}).get("value", math.nan))
        doc["heldout_objective"][law] = vals
        spread = max(vals) / min(vals) - 1.0
        print(f"| {law} | " + " | ".join(f"{v:.4g}" for v in vals) + f" | {100 * spread:.1f} % |")
    print("\n## ffc against fbc on the held-out arms (steady E_p, sum of the joints)\n")
    print("| seed dir | arms | mean E_p ffc / fbc (rad²) | ratio of means [95 % CI] | median "
          "per-arm ratio [95 % CI] | P(ffc better) [95 % CI] | chatter ffc / fbc | diverged "
          "ffc / fbc |\n|---|---|---|---|---|---|---|---|")
    for run in runs:
        rows, values = load_runs(Path(run) / heldout / "runs.csv")
        ref = next(r["law"] for r in rows if r["law"].startswith("idc_")
                   and not r["law"].endswith("_tuned"))   # the reference idc
        pairs, by = _pairs(rows, "ffc_tuned", "fbc_tuned")
        s = ratio_stats(list(pairs.values()), rng)
        ch = {lab: chatter_count(by, lab, ref) for lab in ("ffc_tuned", "fbc_tuned")}
        doc["ffc_vs_fbc"][str(run)], doc["chatter"][str(run)] = s, ch
        smooth = {i for i, (a, b) in pairs.items()
                  if max(row_chatter_ratio(a, by[ref][i]), row_chatter_ratio(b, by[ref][i]))
                  <= CHATTER_FACTOR}
        doc["split"][str(run)] = split_stats(pairs, values, rng, smooth)
        doc.setdefault("chatter_by_counts", {})[str(run)] = chatter_by_counts(by, values, ref)
        doc.setdefault("objective_ratio", {})[str(run)] = objective_ratio(pairs, by[ref], obj,
                                                                          rng_objective)
        print(f"| {Path(run).name} | {s['arms']} | {s['mean_a']:.3g} / {s['mean_b']:.3g} | "
              f"{_ci(s, 'ratio_of_means')} | {_ci(s, 'median_ratio')} | "
              f"{_ci(s, 'p_a_better', '.3f')} | {ch['ffc_tuned'][0]} / {ch['fbc_tuned'][0]} "
              f"of {ch['fbc_tuned'][1]} | {s['diverged_a']} / {s['diverged_b']} |")
    print("\n## What decides it: ffc / fbc where neither chatters, by sensor delay and by "
          "largest realized gain\n")
    print("| seed dir | arms | n | ratio of means [95 % CI] | median ratio [95 % CI] | "
          "P(ffc better) |\n|---|---|---|---|---|---|")
    for run, split in doc["split"].items():
        for what, s in split.items():
            if s["arms"]:
                print(f"| {Path(run).name} | {what} | {s['arms']} | {_ci(s, 'ratio_of_means')} "
                      f"| {_ci(s, 'median_ratio')} | {s['p_a_better']:.3f} |")
    print("\n## Chattering arms by encoder resolution (counts per revolution)\n")
    for run, split in doc["chatter_by_counts"].items():
        for label, groups in split.items():
            print(f"- {Path(run).name} {label}: " + ", ".join(
                f"{c}: {k} / {n} ({100 * k / n:.0f} %)" for c, (k, n) in groups.items()))
    print("\n## ffc against fbc in the tuning objective (chatter and saturation penalties "
          "included)\n")
    print("| seed dir | arms | objective ffc / fbc (rad²) | ratio [95 % CI] |\n|---|---|---|---|")
    for run, s in doc["objective_ratio"].items():
        print(f"| {Path(run).name} | {s['arms']} | {s['mean_a']:.4g} / {s['mean_b']:.4g} | "
              f"{_ci(s, 'ratio_of_means')} |")
    return doc


def check_tracked(run, n, spec_file="config/tuning/fair_real.yaml"):
    """{law: True when the tracked design's rows on the first n held-out arms equal the run's}."""
    from ridc_control.scenario import load_scenario
    from ridc_control.sweep import draw_samples, fixed_values, run_chunk
    from ridc_control.tune_heldout import heldout_spec
    from ridc_control.tune_spec import load_tune_spec

    doc = json.loads((Path(run) / "summary.json").read_text())["spec"]
    seed, trials, samples = doc["seed"], doc["trials"], doc["samples"]
    spec = load_tune_spec(spec_file, seed=seed)
    folder = (f"seed{seed}" + ("" if samples == spec.samples else f"_{samples}arms")
              + ("" if trials == spec.trials else f"_{trials}"))
    hs = heldout_spec(spec, LAWS)
    arms = draw_samples(hs)[:n]
    rows, _ = load_runs(Path(run) / "heldout" / "runs.csv")
    out = {}
    for law in LAWS:
        p = load_scenario(Path(spec_file).parent / "fair_real_best" / folder / f"{law}.yaml")
        got = run_chunk(law, fixed_values("set", spec.raw["uncertainty"]["set"], p), arms,
                        hs.duration)
        ref = {r["sample"]: r for r in rows if r["law"] == f"{law}_tuned"}
        out[law] = all(g[k] == ref[i][k] or (math.isnan(g[k]) and math.isnan(ref[i][k]))
                       for i, g in enumerate(got) for k in ("E_p_steady_1", "E_p_steady_2",
                                                            "dtau_steady_1", "dtau_steady_2"))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="ridc-tune run directories (one per seed)")
    ap.add_argument("--heldout", default="heldout",
                    help="held-out folder of each: heldout (default) or heldout_<check>")
    ap.add_argument("--plateau-only", action="store_true",
                    help="the plateau table only (run directories tuned with --no-heldout)")
    ap.add_argument("--json", type=Path, help="write every statistic here too")
    ap.add_argument("--tracked", type=int, metavar="N",
                    help="only re-run N held-out arms with the tracked designs and compare")
    args = ap.parse_args(argv)
    if args.tracked:
        for run in args.runs:
            print(run, "tracked designs give the same rows:", check_tracked(run, args.tracked))
        return 0
    doc = report(args.runs, None if args.plateau_only else args.heldout)
    if args.json:
        args.json.write_text(json.dumps(doc, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
