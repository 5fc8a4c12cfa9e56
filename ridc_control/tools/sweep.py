"""``ridc-sweep``: the four laws over a distribution of uncertain arms (batched, paired).

    ridc-sweep SPEC.yaml [--samples N] [--seed S] [--out DIR] [--scheduler tcp://HOST:PORT]
               [--workers N] [--batch-size B] [--no-plot]
    ridc-sweep --report DIR     # statistics and figures again from DIR's runs.csv, nothing re-run

Writes into DIR (default ``runs/sweep-<spec name>``): ``runs.csv`` (one row per sample x law:
the sampled values in ``ridc-sim --set`` form, every metric), ``summary.json`` (the spec, the
package version and commit, wall time, the statistics), ``spec.yaml`` and ``figures/``
(E_p distributions, the ffc/fbc ratio against each sampled parameter, and the samples where
ffc does best and worst against fbc re-run with errors, torques, rho and ||Theta^||). The
spec format is in :mod:`ridc_control.sweep`; the statistics in :mod:`ridc_control.sweep_report`.
By default the batches run in one process per core; ``--scheduler`` sends them to a Dask
distributed scheduler (README, "Robustness over uncertain arms").
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import yaml

from .. import interrupts
from ..errors import RidcError
from ..executor import Executor
from ..outputs import fresh_dir, os_reason, writable_dir
from ..progress import Progress
from ..sweep import SweepSpecError, load_spec, run_sweep
from ..sweep_report import (format_summary, load_run_dir, plot_examples, plot_sweep, summarise,
                            write_table)
from ..provenance import git_commit, package_version

__all__ = ["main", "build_parser"]


def build_parser():
    ap = argparse.ArgumentParser(prog="ridc-sweep", description=__doc__.split("\n\n")[0])
    ap.add_argument("spec", nargs="?", help="sweep spec (YAML)")
    ap.add_argument("--report", metavar="DIR",
                    help="re-read DIR/runs.csv and DIR/spec.yaml: print the statistics, "
                    "rewrite DIR/summary.json's statistics and the figures")
    ap.add_argument("--samples", type=int, help="number of sampled arms (overrides the spec)")
    ap.add_argument("--seed", type=int, help="random seed (overrides the spec)")
    ap.add_argument("--out", help="run directory (default runs/sweep-<spec name>)")
    ap.add_argument("--scheduler", metavar="ADDRESS",
                    help="Dask scheduler, e.g. tcp://10.0.0.5:8786")
    ap.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    ap.add_argument("--batch-size", type=int, help="closed loops per batch (overrides the spec)")
    ap.add_argument("--no-plot", action="store_true", help="skip the figures")
    ap.add_argument("--no-progress", action="store_true",
                    help="no progress bar (there is none when stderr is not a terminal)")
    return ap


def _report(path, plot):
    path = Path(path)
    try:
        spec, rows, values = load_run_dir(path)
        summary = path / "summary.json"
        doc = json.loads(summary.read_text()) if summary.exists() else {}
    except (OSError, KeyError, ValueError) as exc:
        print(f"ridc-sweep: cannot read the sweep in {path}: {exc}", file=sys.stderr)
        return 2
    summary = summarise(spec, rows)
    doc.update(summary)
    (path / "summary.json").write_text(json.dumps(doc, indent=2))
    if plot:
        plot_sweep(spec, rows, values, path / "figures")
        plot_examples(spec, rows, values, path / "figures")
    print(format_summary(summary))
    return 0


@interrupts.ctrl_c_never_lost()   # a Ctrl-C that Python drops is raised at the next task
def main(argv=None):
    args = build_parser().parse_args(argv)
    if args.report:
        return _report(args.report, not args.no_plot)
    if not args.spec:
        print("ridc-sweep: give a sweep spec (SPEC.yaml) or --report DIR", file=sys.stderr)
        return 2
    out = None
    try:
        if args.workers is not None and args.workers < 1:
            raise SweepSpecError(f"--workers must be >= 1, got {args.workers}")
        if args.batch_size is not None and args.batch_size < 1:
            raise SweepSpecError(f"--batch-size must be >= 1, got {args.batch_size}")
        spec = load_spec(args.spec, samples=args.samples, seed=args.seed)
        if args.batch_size is not None:
            spec.batch_size = args.batch_size
        # a new sweep never replaces an earlier one's files, nor mixes with its figures
        out = fresh_dir(args.out or Path("runs") / f"sweep-{Path(args.spec).stem}", "--out",
                        hint=" (ridc-sweep --report DIR re-reads a sweep)", create=False)
        with Executor(workers=args.workers, scheduler=args.scheduler) as executor:
            writable_dir(out, "--out")
            print(f"ridc-sweep: {spec.samples} samples x {len(spec.laws)} laws "
                  f"({', '.join(spec.laws)}), {spec.duration:g} s each, scenario {spec.scenario}, "
                  f"seed {spec.seed} -> {out}", file=sys.stderr)
            with Progress("ridc-sweep", unit="run", quiet=args.no_progress) as bar:
                rows, values, info = run_sweep(spec, executor=executor, progress=bar)
    except RidcError as exc:
        print(f"ridc-sweep: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ridc-sweep: interrupted" + (f"; nothing written to {out}" if out else ""),
              file=sys.stderr)
        return 130
    try:
        return _write_sweep(args, spec, out, rows, values, info)
    except OSError as exc:
        print(f"ridc-sweep: cannot write {exc.filename or out}: {os_reason(exc)}", file=sys.stderr)
        return 1


def _write_sweep(args, spec, out, rows, values, info):
    """The run directory's files, the statistics printed."""
    write_table(out / "runs.csv", spec, rows, values)
    summary = summarise(spec, rows)
    (out / "spec.yaml").write_text(yaml.safe_dump(spec.raw, sort_keys=False))
    doc = {"spec": spec.raw, "package_version": package_version(), "git_commit": git_commit(),
           "cpus": os.cpu_count(), "batch_size": spec.batch_size, **info, **summary}
    (out / "summary.json").write_text(json.dumps(doc, indent=2))
    figures = [] if args.no_plot else (plot_sweep(spec, rows, values, out / "figures")
                                       + plot_examples(spec, rows, values, out / "figures"))
    print(format_summary(summary))
    print(f"\n{info['runs']} runs in {info['wall_time_s']:.1f} s ({info['runs_per_s']:.1f} runs/s, "
          f"{info['executor']}); table {out / 'runs.csv'}, summary {out / 'summary.json'}"
          + (f", figures {out / 'figures'}" if figures else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
