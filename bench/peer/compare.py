#!/usr/bin/env python3
"""Largest difference over the common output rows of two probe CSVs (hobtwin's or the peer's).

    python compare.py REFERENCE.csv OTHER.csv [OTHER.csv ...]

Both files need t_s, core_c, z2mm_c and top_c columns (hobtwin's --csv has more; they are
ignored). Rows are matched on t_s. Prints, per OTHER, max |OTHER - REFERENCE| of each probe and
the time where it occurs.
"""

import csv
import sys

PROBES = ("core_c", "z2mm_c", "top_c")


def load(path):
    with open(path, newline="") as f:
        return {round(float(row["t_s"]), 6): {p: float(row[p]) for p in PROBES} for row in csv.DictReader(f)}


def max_differences(reference, other):
    """{probe: (max |difference|, at t_s)} over the rows both files have."""
    common = sorted(set(reference) & set(other))
    if not common:
        raise SystemExit("no common t_s rows")
    out = {}
    for p in PROBES:
        out[p] = max((abs(other[t][p] - reference[t][p]), t) for t in common)
    return out, len(common)


def main():
    if len(sys.argv) < 3:
        raise SystemExit(__doc__)
    reference = load(sys.argv[1])
    for path in sys.argv[2:]:
        diffs, rows = max_differences(reference, load(path))
        text = "  ".join(f"{p} {d:.4f} (t={t:g})" for p, (d, t) in diffs.items())
        print(f"{path}: {rows} rows  {text}")


if __name__ == "__main__":
    main()
