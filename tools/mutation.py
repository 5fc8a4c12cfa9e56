"""Mutation testing of the core with cosmic-ray (``make mutation``; not part of ``make test``).

Each group below is a few core modules and the fast tests that should catch a change in them.
For each group: a copy of the tracked tree under ``--out`` (the working tree is never mutated,
so an interrupted run leaves no mutant behind), ``cosmic-ray init`` lists every mutant, a
seeded sample of ``--sample`` of them is kept (the others are marked skipped), ``cosmic-ray
exec`` applies each kept mutant to the copy and runs the group's tests on it (``pytest -x``:
a failure kills the mutant), and the survivors are written out with their diffs.

The tests run with ``NUMBA_DISABLE_JIT=1``: the compiled kernels (``*kernels.py``) run as
Python, so a mutant of a kernel is what runs (with the JIT, each mutant of a kernel module
would recompile every kernel, minutes each). Excluded operators, and why:

* ``RemoveDecorator``: without the JIT, dropping ``@njit`` changes nothing (equivalent).
* replacements by ``|``, ``&``, ``^``, ``<<``, ``>>``: on float arithmetic they raise
  TypeError at the first call, so any test kills them; they would take most of a sample.

Run it with cosmic-ray's own Python (the Makefile's ``.venv-mutation``); the tests run with
``--python`` (the project's ``.venv``). Output: ``OUT/summary.md`` (the table of the README's
development section), ``OUT/summary.json``, ``OUT/GROUP.survivors.txt`` (each survivor's diff).
"""
from __future__ import annotations

import argparse
import json
import os
import random
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: group: (modules mutated, tests run on each mutant; fast under NUMBA_DISABLE_JIT=1)
GROUPS = {
    "fuzzy": (["ridc_control/fuzzy.py"], ["test/test_fuzzy.py"]),
    "hinf": (["ridc_control/hinf.py"], ["test/test_hinf.py", "test/test_reference_hinf.py"]),
    "laws": (["ridc_control/laws.py"], ["test/test_laws.py"]),
    # and three tests of other files (not the whole files, many times slower without the JIT):
    # the per-joint estimator against its reference, the projection and anti-windup of Theta^
    "law_kernels": (["ridc_control/law_kernels.py"], [
        "test/test_laws.py", "test/test_fuzzy.py",
        "test/test_kernels.py::test_per_joint_estimator_equals_the_reference",
        "test/test_adaptation_protections.py::"
        "test_the_projection_keeps_theta_in_the_ball_and_equals_the_reference",
        "test/test_adaptation_protections.py::"
        "test_anti_windup_freezes_theta_exactly_on_saturated_steps"]),
    "ridc_sim": (["ridc_sim/plant.py", "ridc_sim/kernels.py", "ridc_sim/friction.py",
                  "ridc_sim/arm.py"], ["test/test_plant.py", "test/test_dynamics.py",
                                         "test/test_real_loop.py"]),
    "recover": (["ridc_control/bag/recover.py"], ["test/test_bag_recover.py"]),
}
EXCLUDED = ["core/RemoveDecorator",
            r"core/ReplaceBinaryOperator_.*_(BitOr|BitAnd|BitXor|LShift|RShift)$"]


def copy_tree(dest: Path):
    """The tracked and untracked-but-not-ignored files of the repository, copied to ``dest``."""
    files = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
                           cwd=ROOT, capture_output=True, check=True).stdout.decode().split("\0")
    if dest.exists():
        shutil.rmtree(dest)
    for rel in filter(None, files):
        src = ROOT / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)


def test_command(python, tests) -> str:
    return " ".join([shlex.quote(python), "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
                     "-W", "ignore"] + tests)


def write_config(path: Path, modules, tests, python, timeout):
    command = test_command(python, tests)
    lines = ["[cosmic-ray]",
             "module-path = " + json.dumps(modules),
             f"timeout = {timeout:g}",
             "excluded-modules = []",
             "test-command = " + json.dumps(command),
             "", "[cosmic-ray.distributor]", 'name = "local"',
             "", "[cosmic-ray.filters.operators-filter]",
             "exclude-operators = " + json.dumps(EXCLUDED), ""]
    path.write_text("\n".join(lines))


def keep_sample(session: Path, size: int, seed: int) -> tuple[int, int]:
    """Mark all but a seeded sample of ``size`` pending mutants skipped; (pending, kept)."""
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import WorkerOutcome, WorkResult
    with use_db(str(session), WorkDB.Mode.open) as db:
        pending = sorted(db.pending_work_items, key=lambda w: w.job_id)
        keep = set()
        if size < len(pending):
            # sorted by place, not job id (random uuids): the same seed keeps the same mutants
            pending.sort(key=lambda w: [(str(m.module_path), m.operator_name, m.occurrence)
                                        for m in w.mutations])
            keep = {w.job_id for w in random.Random(seed).sample(pending, size)}
            skip = [w.job_id for w in pending if w.job_id not in keep]
            db.set_multiple_results(skip, WorkResult(output="not in the sample",
                                                     worker_outcome=WorkerOutcome.SKIPPED))
        return len(pending), len(keep) if keep else len(pending)


def results(session: Path) -> dict:
    """Counts and survivors of a finished session."""
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import TestOutcome, WorkerOutcome
    out = {"mutants": 0, "killed": 0, "timeout": 0, "incompetent": 0, "survived": 0,
           "survivors": []}
    with use_db(str(session), WorkDB.Mode.open) as db:
        for item, result in db.completed_work_items:
            if result.worker_outcome == WorkerOutcome.SKIPPED:
                continue
            out["mutants"] += 1
            if result.test_outcome == TestOutcome.SURVIVED:
                out["survived"] += 1
                m = item.mutations[0]
                out["survivors"].append({"module": str(m.module_path), "line": m.start_pos[0],
                                         "operator": m.operator_name,
                                         "occurrence": m.occurrence, "diff": result.diff})
            elif result.test_outcome == TestOutcome.KILLED:
                out["killed"] += 1
                out["timeout"] += (result.output or "") == "timeout"
            else:   # the tests could not be run (cosmic-ray counts these as killed; not here)
                out["incompetent"] += 1
    out["survivors"].sort(key=lambda s: (s["module"], s["line"]))
    return out


def test_env(tree: Path) -> dict:
    """The tests' environment: the kernels as Python, the copy's sources first, no .pyc (a
    mutant written within the second of the last one must not reuse its bytecode)."""
    return dict(os.environ, NUMBA_DISABLE_JIT="1", PYTHONPATH=str(tree),
                PYTHONDONTWRITEBYTECODE="1")


def write_survivors(path: Path, survivors):
    with open(path, "w") as fh:
        for s in survivors:
            fh.write(f"== {s['module']}:{s['line']} {s['operator']} #{s['occurrence']}\n"
                     f"{s['diff']}\n")


def run_group(name, out: Path, tree: Path, args) -> dict:
    modules, tests = GROUPS[name]
    cfg, session = out / f"{name}.toml", out / f"{name}.sqlite"
    write_config(cfg, modules, tests, args.python, args.timeout)
    session.unlink(missing_ok=True)
    cr = str(Path(sys.executable).with_name("cosmic-ray"))
    env = test_env(tree)
    subprocess.run([cr, "init", str(cfg), str(session)], cwd=tree, env=env, check=True)
    subprocess.run([str(Path(sys.executable).with_name("cr-filter-operators")), str(session),
                    str(cfg)], cwd=tree, env=env, check=True)
    pending, kept = keep_sample(session, args.sample, args.seed)
    t0, c0 = time.monotonic(), os.times()
    base = subprocess.run(shlex.split(test_command(args.python, tests)), cwd=tree, env=env,
                          capture_output=True, text=True)
    if base.returncode != 0:
        raise SystemExit(f"mutation: the tests of group {name} fail on the unmutated tree:\n"
                         + (base.stdout + base.stderr)[-3000:])
    subprocess.run([cr, "exec", str(cfg), str(session)], cwd=tree, env=env, check=True)
    c1 = os.times()
    res = results(session)
    res.update(group=name, modules=modules, tests=tests, candidates=pending, sampled=kept,
               wall_s=round(time.monotonic() - t0, 1),
               cpu_s=round(c1.children_user + c1.children_system
                           - c0.children_user - c0.children_system, 1))
    write_survivors(out / f"{name}.survivors.txt", res["survivors"])
    return res


def retest_survivors(name, out: Path, tree: Path, args, first: dict) -> dict:
    """The survivors of an earlier run of group ``name`` (its session in ``out``) run again on
    the current tests (the tree copied anew): which of them the tests written since then kill."""
    import sqlite3
    session = out / f"{name}.sqlite"
    con = sqlite3.connect(session)
    with con:
        con.execute("DELETE FROM work_results WHERE test_outcome = 'SURVIVED'")
    con.close()
    env = test_env(tree)
    write_config(out / f"{name}.toml", *GROUPS[name], args.python, args.timeout)
    c0 = os.times()
    cr = str(Path(sys.executable).with_name("cosmic-ray"))
    subprocess.run([cr, "exec", str(out / f"{name}.toml"), str(session)], cwd=tree, env=env,
                   check=True)
    c1 = os.times()
    res = results(session)
    res.update({k: first[k] for k in ("group", "modules", "candidates", "sampled")},
               tests=GROUPS[name][1], survived_first=first.get("survived_first", first["survived"]),
               cpu_s=first["cpu_s"] + round(c1.children_user + c1.children_system
                                            - c0.children_user - c0.children_system, 1))
    write_survivors(out / f"{name}.survivors.txt", res["survivors"])
    return res


def table(rows) -> str:
    retested = any("survived_first" in r for r in rows)
    lines = ["| group (modules) | tests | mutants (of) | killed | survived | not run |"
             + (" survived before the new tests |" if retested else ""),
             "|---|---|---|---|---|---|" + ("---|" if retested else "")]
    for r in rows:
        mods = ", ".join(Path(m).name for m in r["modules"])
        tests = ", ".join(Path(t).name for t in r["tests"])
        lines.append(f"| {r['group']} ({mods}) | {tests} | {r['mutants']} ({r['candidates']}) | "
                     f"{r['killed']} | {r['survived']} | {r['incompetent']} |"
                     + (f" {r.get('survived_first', r['survived'])} |" if retested else ""))
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="mutation", description=__doc__.split("\n\n")[0])
    ap.add_argument("--groups", default=",".join(GROUPS),
                    help="comma-separated: " + ", ".join(GROUPS))
    ap.add_argument("--sample", type=int, default=60, help="mutants tested per group (seeded)")
    ap.add_argument("--seed", type=int, default=21)
    ap.add_argument("--timeout", type=float, default=120.0, help="seconds per mutant's tests")
    ap.add_argument("--python", default=str(ROOT / ".venv" / "bin" / "python"),
                    help="the Python that runs the tests (the project's venv)")
    ap.add_argument("--out", default=str(ROOT / "runs" / "mutation"))
    ap.add_argument("--retest-survivors", action="store_true",
                    help="run the survivors of the last run in --out again on the current tests")
    args = ap.parse_args(argv)
    args.python = os.path.abspath(args.python)   # the tests run in the copy, not here
    groups = [g for g in args.groups.split(",") if g]
    unknown = [g for g in groups if g not in GROUPS]
    if unknown:
        ap.error(f"unknown group(s) {unknown}; known: {', '.join(GROUPS)}")
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    tree = out / "tree"
    copy_tree(tree)
    rows = []
    first = {r["group"]: r for r in json.loads((out / "summary.json").read_text())} \
        if args.retest_survivors else {}
    for name in groups:
        if args.retest_survivors:
            rows.append(retest_survivors(name, out, tree, args, first[name]))
        else:
            rows.append(run_group(name, out, tree, args))
        print(f"mutation: {name}: {rows[-1]['killed']} of {rows[-1]['mutants']} killed "
              f"({rows[-1]['cpu_s']:.0f} s CPU)", flush=True)
        if args.retest_survivors:   # the groups not retested keep their rows
            done = {r["group"]: r for r in rows}
            rows = [done.get(g, row) for g, row in first.items()]
        (out / "summary.json").write_text(json.dumps(rows, indent=2))
    text = table(rows) + "\n"
    (out / "summary.md").write_text(text)
    print(text)
    for r in rows:
        for s in r["survivors"]:
            print(f"survived: {s['module']}:{s['line']} {s['operator']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
