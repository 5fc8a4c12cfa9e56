"""``ridc-tune``: each law's design gains tuned by Optuna (TPE) over a distribution of uncertain
arms, then every law's best gains compared on held-out arms.

    ridc-tune SPEC.yaml [--trials N] [--samples M] [--seed S] [--out DIR]
              [--scheduler tcp://HOST:PORT] [--workers N] [--no-heldout] [--no-checks]
              [--no-compare-base] [--no-plot]

Writes into DIR (default ``runs/tune-<spec name>``): ``study.db`` (Optuna's SQLite storage, one
study per law: re-running the same command resumes it, a larger ``--trials`` extends it),
``trials.csv`` (every trial: state, objective, best so far, parameters, objective terms, the
reason of a pruned or failed trial), ``convergence.png``, ``best/<law>.yaml`` (the base scenario
with the tuned ``controller:`` values, for ``ridc-sim --scenario``, ``ridc-experiment --scenario``
and ``controller_node --ros-args --params-file``), ``reference_idc.json`` (the reference idc's
runs on the training arms, for the chatter term), ``heldout/`` (the sweep's table and summary
of every law's tuned gains, the base gains and the reference idc on the held-out arms, with the
tuning objective of each), ``heldout_<check>/`` (the same for each of ``heldout.checks``),
``summary.json`` (each law's plateau: the best after half the trials and after all) and
``report.md``. The spec format is in :mod:`ridc_control.tune_spec`.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import sys
from dataclasses import replace
from pathlib import Path

import yaml

from .. import interrupts
from ..errors import RidcError
from ..executor import Executor
from ..outputs import os_reason, writable_dir
from ..progress import Progress
from ..sweep_report import format_summary, plot_sweep, summarise, write_table
from ..tune import (TuneSpecError, best_draws, best_scenario, importances, load_tune_spec,
                    plateau, plot_convergence, run_tuning, trials_table, write_scenario)
from ..tune_heldout import heldout_configs, heldout_objective, reference_label, run_heldout
from ..provenance import git_commit, package_version

__all__ = ["main", "build_parser", "heldout_tables", "objective_table"]


def build_parser():
    ap = argparse.ArgumentParser(prog="ridc-tune", description=__doc__.split("\n\n")[0])
    ap.add_argument("spec", help="tuning spec (YAML)")
    ap.add_argument("--trials", type=int, help="trials per law (overrides the spec)")
    ap.add_argument("--samples", type=int, help="sampled arms per trial (overrides the spec)")
    ap.add_argument("--seed", type=int,
                    help="seed of the training arms and the sampler (overrides the spec)")
    ap.add_argument("--out", help="run directory (default runs/tune-<spec name>)")
    ap.add_argument("--scheduler", metavar="ADDRESS",
                    help="Dask scheduler, e.g. tcp://10.0.0.5:8786")
    ap.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    ap.add_argument("--no-heldout", action="store_true",
                    help="tune only: skip the held-out evaluation")
    ap.add_argument("--no-checks", action="store_true",
                    help="skip the spec's heldout.checks (the main held-out sweep still runs)")
    ap.add_argument("--no-compare-base", action="store_true",
                    help="held out: the tuned designs and the reference idc only, not the base "
                         "design of every law (overrides heldout.compare_base)")
    ap.add_argument("--no-plot", action="store_true", help="skip the figures")
    ap.add_argument("--no-progress", action="store_true",
                    help="no progress bars (there are none when stderr is not a terminal)")
    return ap


def _best_so_far(studies) -> str:
    """``best: fbc 0.0123, idc -``: each law's best objective so far, for the progress bar."""
    best = []
    for law, s in studies.items():
        try:
            best.append(f"{law} {s.best_value:.3g}")
        except ValueError:   # no complete trial yet
            best.append(f"{law} -")
    return "best: " + ", ".join(best)


def heldout_tables(summary, laws, base_name) -> str:
    """Markdown: the tuned laws (sweep format), the base gains, and tuned vs base per law."""
    def subset(labels, pairs=None):
        return {"laws": {k: v for k, v in summary["laws"].items() if k in labels},
                "pairs": [p for p in summary["pairs"]
                          if (pairs is None and p["A"] in labels and p["B"] in labels)
                          or (pairs is not None and (p["A"], p["B"]) in pairs)]}
    tuned = [f"{law}_tuned" for law in laws]
    base = [f"{law}_{base_name}" for law in laws]
    out = ["#### Tuned gains", "", format_summary(subset(tuned))]
    if any(b in summary["laws"] for b in base):
        out += ["", f"#### `{base_name}` gains", "", format_summary(subset(base))]
        pairs = {(t, b) for t, b in zip(tuned, base)}
        sub = subset([], pairs)
        table = format_summary(sub).split("\n")
        i = next(k for k, line in enumerate(table) if line.startswith("| A vs B"))
        out += ["", f"#### Tuned vs `{base_name}` gains, same law, same arms", "",
                "\n".join(table[i:])]
    return "\n".join(out)


def _write_trials(out, studies, plot):
    cols, rows = trials_table(studies)
    with open(out / "trials.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        w.writerows(rows)
    if plot:
        plot_convergence(studies, out / "convergence.png")


def _best_designs(spec, studies, out, spec_name):
    """({law: best draws or None}, {law: summary entry}); writes out/best/<law>.yaml."""
    best, laws_doc = {}, {}
    base_name = Path(spec.scenario).stem
    for law, study in studies.items():
        draws = best_draws(study)
        best[law] = draws
        states, pruned = {}, {}
        for t in study.get_trials(deepcopy=False):
            states[t.state.name] = states.get(t.state.name, 0) + 1
            if t.state.name == "PRUNED":
                kind = t.user_attrs.get("pruned_kind", "infeasible")
                pruned[kind] = pruned.get(kind, 0) + 1
        entry = {"trials": states, "pruned": pruned, "plateau": plateau(study),
                 "importances": importances(study)}
        if draws is not None:
            bt = study.best_trial
            entry.update(best_value=bt.value, best_trial=bt.number, best_params=draws,
                         best_attrs=dict(bt.user_attrs))
            header = (f"ridc-tune {spec_name}: law {law}, best of {spec.trials} trials x "
                      f"{spec.samples} arms, seed {spec.seed} (trial {bt.number}, objective "
                      f"{bt.value:.6g});\nthe {base_name} scenario with the tuned controller "
                      "values.")
            path = write_scenario(out / "best" / f"{law}.yaml", best_scenario(spec, law, draws),
                                  header=header)
            entry["scenario_file"] = str(path)
        laws_doc[law] = entry
    return best, laws_doc


def _tuning_report(spec, spec_name, info, laws_doc):
    lines = [f"# ridc-tune {spec_name}", "",
             f"{spec.trials} trials x {spec.samples} arms per law ({spec.duration:g} s runs), "
             f"seed {spec.seed}, tuning wall time {info['tuning_wall_time_s']:.0f} s on "
             f"{info['executor']}.", ""]
    if info.get("screen"):
        s = info["screen"]
        lines += [f"Margin screen: stable up to g = {s['gain']:.4g} with {s['delay']} period(s) "
                  f"of delay at dt = {s['dt'] * 1e3:g} ms.", ""]
    lines += ["| law | best objective | trial | complete / pruned (unstable, infeasible) / "
              "failed | last half improved the best by |", "|---|---|---|---|---|"]
    for law, e in laws_doc.items():
        t, p, pl = e["trials"], e["pruned"], e["plateau"]
        imp = f"{100 * pl['improvement']:.2f} %" if "improvement" in pl else "-"
        lines.append(f"| {law} | {e.get('best_value', float('nan')):.6g} | "
                     f"{e.get('best_trial', '-')} | {t.get('COMPLETE', 0)} / "
                     f"{t.get('PRUNED', 0)} ({p.get('unstable', 0)}, {p.get('infeasible', 0)}) / "
                     f"{t.get('FAIL', 0)} | {imp} |")
    return lines


def _heldout_stage(spec, configs, executor, out, name, check, args):
    """One held-out sweep (the held-out arms, or a check of them): files in out/NAME/;
    returns (summary with its objective and info, report lines)."""
    label = "held-out" if check is None else f"held-out check {name}"
    print(f"ridc-tune: {label}, {(check or {}).get('samples') or spec.heldout['samples']} arms "
          f"(seed {spec.heldout['seed']}) x {len(configs)} configurations", file=sys.stderr)
    with Progress(f"ridc-tune {label}", unit="run", quiet=args.no_progress) as bar:
        hs, hrows, hvalues, hinfo = run_heldout(spec, configs, executor, progress=bar,
                                                check=check)
    hdir = out / name
    hdir.mkdir(exist_ok=True)
    write_table(hdir / "runs.csv", hs, hrows, hvalues)
    summary = summarise(hs, hrows, chatter_reference=reference_label(spec))
    summary["objective"] = heldout_objective(spec, hrows)
    (hdir / "spec.yaml").write_text(yaml.safe_dump(hs.raw, sort_keys=False))
    (hdir / "summary.json").write_text(json.dumps({"spec": hs.raw, **hinfo, **summary},
                                                  indent=2))
    tuned = [c[0] for c in configs if c[0].endswith("_tuned")]
    if not args.no_plot and tuned:
        pair = ("ffc_tuned", "fbc_tuned") if {"ffc_tuned", "fbc_tuned"} <= set(tuned) else None
        plot_sweep(replace(hs, laws=tuned), [r for r in hrows if r["law"] in tuned], hvalues,
                   hdir / "figures", pair=pair)
    what = "" if check is None else f" with {check['set']}" if check["set"] else ""
    dur = f", {hs.duration:g} s runs"
    lines = ["", f"## {label}: {hs.samples} arms, seed {hs.seed}{what}{dur} "
             f"({hinfo['heldout_runs']} runs in {hinfo['heldout_wall_time_s']:.0f} s)", "",
             heldout_tables(summary, spec.laws, Path(spec.scenario).stem), "",
             objective_table(summary["objective"])]
    return {**summary, "info": hinfo, "check": check}, lines


def objective_table(objective) -> str:
    """Markdown: the tuning objective of every config on held-out arms, with its terms."""
    lines = ["| design | objective | mean tracking | mean saturation penalty | mean chatter "
             "penalty | chattering arms | diverged arms |", "|---|---|---|---|---|---|---|"]
    for label, o in objective.items():
        lines.append(f"| {label} | {o['value']:.4g} | {o['mean_tracking']:.4g} | "
                     f"{o['mean_saturation_penalty']:.3g} | {o['mean_chatter_penalty']:.3g} | "
                     f"{o['chattering_arms']} / {o['arms']} | {o['diverged_arms']} |")
    return "\n".join(lines)


def _run(args, spec, out, executor):
    spec_name = Path(args.spec).name
    (out / "spec.yaml").write_text(yaml.safe_dump(spec.raw, sort_keys=False))
    print(f"ridc-tune: {len(spec.laws)} laws ({', '.join(spec.laws)}), {spec.trials} trials x "
          f"{spec.samples} arms each, {spec.duration:g} s runs, generations of "
          f"{spec.generation}, seed {spec.seed} -> {out}", file=sys.stderr)
    with Progress("ridc-tune", unit="trial", quiet=args.no_progress) as bar:
        def show(done, total, studies):
            bar(done, total, _best_so_far(studies))
        studies, info = run_tuning(spec, out, executor, progress=show)
    _write_trials(out, studies, not args.no_plot)
    best, laws_doc = _best_designs(spec, studies, out, spec_name)
    doc = {"spec": spec.raw, "package_version": package_version(), "git_commit": git_commit(),
           "cpus": os.cpu_count(), "budget": {"trials_per_law": spec.trials,
                                              "samples_per_trial": spec.samples,
                                              "duration_s": spec.duration},
           **info, "laws": laws_doc}
    report = _tuning_report(spec, spec_name, info, laws_doc)
    compare = False if args.no_compare_base else None
    configs = heldout_configs(spec, best, compare_base=compare)
    if not args.no_heldout and spec.heldout["samples"] > 0 and configs:
        summary, lines = _heldout_stage(spec, configs, executor, out, "heldout", None, args)
        doc.update(summary.pop("info"), heldout=summary)
        report += lines
        checks = {} if args.no_checks else spec.heldout["checks"]
        for name, check in checks.items():
            summary, lines = _heldout_stage(spec, configs, executor, out, f"heldout_{name}",
                                            check, args)
            doc.setdefault("checks", {})[name] = summary
            report += lines
    (out / "summary.json").write_text(json.dumps(doc, indent=2, default=str))
    (out / "report.md").write_text("\n".join(report) + "\n")
    return report


@interrupts.ctrl_c_never_lost()   # a Ctrl-C that Python drops is raised at the next task
def main(argv=None):
    args = build_parser().parse_args(argv)
    executor = None
    interrupted = False
    out = None
    try:
        if args.workers is not None and args.workers < 1:
            raise TuneSpecError(f"--workers must be >= 1, got {args.workers}")
        spec = load_tune_spec(args.spec, trials=args.trials, samples=args.samples, seed=args.seed)
        # an existing run directory is resumed (its study.db); one that cannot be written is
        # refused before the executor starts
        out = writable_dir(args.out or Path("runs") / f"tune-{Path(args.spec).stem}", "--out",
                           create=False)
        executor = Executor(workers=args.workers, scheduler=args.scheduler)
        writable_dir(out, "--out")
        report = _run(args, spec, out, executor)
    except RidcError as exc:
        print(f"ridc-tune: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:   # the study keeps every finished trial (study.db)
        interrupted = True
        print("ridc-tune: interrupted; rerun the same command to resume", file=sys.stderr)
        return 130
    except OSError as exc:   # a full disk, a file the run directory cannot take
        print(f"ridc-tune: cannot write {exc.filename or out}: {os_reason(exc)}", file=sys.stderr)
        return 1
    finally:
        if executor is not None:
            executor.close(abort=interrupted)
    print("\n".join(report))
    print(f"\nrun directory {out}: study.db, trials.csv, best/<law>.yaml, summary.json, "
          "report.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
