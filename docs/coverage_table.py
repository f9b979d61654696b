#!/usr/bin/env python3
"""Which quick case sees which term of the bond laws, and by how much: the table of
docs/LOAD_CASES.md, "Which case sees which term", from `bbr-dem mutate` runs of compare/quick.toml
with each term x (1 + 1e-3) (the commands are in that section).

Usage: python3 docs/coverage_table.py DIR/mutations.json [DIR/mutations.json ...]

Per (term, case, code): the largest predicted relative change over the case's measures (the
exact solve of the code's own law on the Model with the same fault, independent of the code)
and the measure it is in, the code's observed change of that measure, and the outcome.
"""
import json
import sys


def flat(values):
    """A cell's predicted or observed changes, the load case's own ones among them."""
    out = {}
    for m, v in (values or {}).items():
        if isinstance(v, dict):
            out.update({k: x for k, x in v.items() if x is not None})
        elif v is not None:
            out[m] = v
    return out


def main(paths):
    rows = []
    for p in paths:
        rep = json.load(open(p))
        for f in rep["faults"]:
            spec = f["spec"]
            if not spec.startswith("stiffness:"):
                continue
            term = spec.split(":")[1]
            for c in f["cells"]:
                pred = flat(c.get("predicted"))
                obs = flat(c.get("observed"))
                if not pred:
                    rows.append((term, c["case"], c["engine"], "-", "-", "-", c["outcome"]))
                    continue
                m = max(pred, key=lambda k: abs(pred[k]))
                seen = f"{obs[m]:+.2e}" if m in obs else "-"
                rows.append((term, c["case"], c["engine"], m, f"{pred[m]:+.2e}", seen, c["outcome"]))
    print("| term x (1 + 1e-3) | quick case | code | measure moved most | predicted | observed | outcome |")
    print("|---|---|---|---|---:|---:|---|")
    for r in rows:
        print("| " + " | ".join(r) + " |")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
