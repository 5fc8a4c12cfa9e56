"""``docs/parameters.md``, generated from the parameter schema (:mod:`ridc_control.params`):
``python -m ridc_control.params_doc > docs/parameters.md``; a test checks that it is current."""
from __future__ import annotations

import textwrap

from .params import NODES, SCHEMA
from .paramspec import ParamSpec

__all__ = ["markdown", "main"]

_EXECUTABLES = {"plant": "plant_node", "controller": "controller_node",
                "trajectory": "trajectory_node", "recorder": "recorder_node",
                "foxglove_bridge": "foxglove_bridge_node"}


def _cell(value) -> str:
    text = "`" + (repr(value) if isinstance(value, str) else str(value)) + "`"
    return text.replace("|", "\\|")


def _bounds(s: ParamSpec) -> str:
    if s.choices:
        return " ".join(f"`{c}`" for c in s.choices)
    if s.low is None:
        return ""
    return f"[{s.low:g}, {s.high:g}]"


def _length(s: ParamSpec) -> str:
    if s.per_joint:
        return "n" if s.per_joint == 1 else f"{s.per_joint}n"
    if isinstance(s.default, list):
        return str(len(s.default)) if s.fixed_length else "any"
    return ""


def _roles(s: ParamSpec) -> str:
    roles = [] if s.sweep == "no" else [f"sweep: {s.sweep}"]
    if s.tune is not None:
        roles.append(f"tune: {s.tune.low:g}..{s.tune.high:g}" + (" log" if s.tune.log else ""))
    if s.launcher is not None:
        roles.append(f"launcher ({s.launcher})" if s.launcher else "launcher")
    if s.read_only:
        roles.append("read-only")
    return "; ".join(roles)


def markdown() -> str:
    """``docs/parameters.md``: every node's parameters as tables, from the schema."""
    intro = ("Generated from `ridc_control/params.py` by `python -m ridc_control.params_doc > "
             "docs/parameters.md`; a test checks that this file is current. Edit the schema, "
             "not this file.",
             "Defaults are the study scenario (`config/study.yaml` repeats them, with the reason "
             "for each); `config/paper.yaml` and `config/ur5.yaml` say where they differ. "
             "Length: `n` one entry per joint, `2n` two per joint (all per-joint lists of a node "
             "agree on n), a number: exactly that many, `any`: any number. Roles: `sweep: vary` "
             "a sweep may draw it per sample, `sweep: batch` one value for a whole batch "
             "(neither: a sweep refuses it); `tune` a design gain `ridc-tune` may move, with the "
             "range it searches when a spec gives none; `launcher` set by `ridc-experiment` "
             "itself (with the option that sets it); `read-only` fixed at start-up. An `int` "
             "is an integer; every other number is a double, and an integer given for it is "
             "taken as that double.")
    lines = ["# Parameters", ""]
    for paragraph in intro:
        lines += [textwrap.fill(paragraph, width=100, break_on_hyphens=False), ""]
    for node in NODES:
        lines += [f"## {_EXECUTABLES[node]} (`/{node}`)", "",
                  "| name | type | default | unit | range / choices | length | roles "
                  "| description |", "|---|---|---|---|---|---|---|---|"]
        for s in SCHEMA[node].values():
            cells = [f"`{s.name}`", s.kind, _cell(s.default), s.unit, _bounds(s), _length(s),
                     _roles(s), s.description.replace("|", "\\|")]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    import argparse
    argparse.ArgumentParser(prog="python -m ridc_control.params_doc",
                            description="Print docs/parameters.md, generated from the node "
                            "suite's parameter schema.").parse_args(argv)
    print(markdown())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
