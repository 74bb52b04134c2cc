"""How many test turns two runs of one system answer differently (issue 18's seed study).

    python3 differ.py A/predictions.csv B/predictions.csv [C/predictions.csv ...]

For each system found in A, prints the turns whose output (utterance, location, spatial
formation, state target) differs in each other file. Standard library only.
"""

import csv
import sys


def outputs(path, system):
    with open(path, newline="") as f:
        return {
            (r["interaction_id"], r["turn"]): (
                r["utterance"],
                r["location"],
                r["spatial_formation"],
                r["state_target"],
            )
            for r in csv.DictReader(f)
            if r["system"] == system
        }


def main(first, others):
    with open(first, newline="") as f:
        systems = sorted({r["system"] for r in csv.DictReader(f)})
    for system in systems:
        a = outputs(first, system)
        for other in others:
            b = outputs(other, system)
            if b:
                differ = sum(1 for k in a if a[k] != b.get(k))
                print(f"{system}\t{other}\t{differ} of {len(a)} differ")


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit("usage: differ.py A/predictions.csv B/predictions.csv [more ...]")
    main(sys.argv[1], sys.argv[2:])
