"""Level-of-detail chain (1.0, 0.5, 0.25) of a generated 25,000-vertex head with 15 dense shapes: time,
vertices/triangles per level and deformation errors. Also the sample head, for errors on a real mouth.

Run on demand:  python benchmarks/lod.py [--vertices N] [--shapes S] [--repeats R]
The head is benchmarks/import_basis.py's generator. It has no mouth, so the relative errors use a nominal
5 cm mouth (which also sets the refinement tolerance, as a real head's mouth would).
The last line printed is a JSON object of the figures. Target on a 2-core machine: ≤ 5 s for the chain.
"""
from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

from import_basis import (
    make_head,  # benchmarks/import_basis.py: the same generated head
)

from assetgen.formats import read_head
from assetgen.lod import LodOptions, build_lods

REPO = Path(__file__).resolve().parent.parent
RATIOS = (1.0, 0.5, 0.25)


def timed_chain(head, options: LodOptions, repeats: int):
    seconds = []
    for _ in range(repeats):
        start = time.perf_counter()
        lods = build_lods(head, RATIOS, options)
        seconds.append(time.perf_counter() - start)
    return statistics.median(seconds), lods


def describe(label: str, seconds: float, lods) -> dict:
    print(f"{label}: {seconds:.2f} s for {RATIOS}")
    levels = []
    for lod in lods:
        r = lod.report
        print(f"  {r.ratio:>4g}: {r.vertices:>6} vertices ({r.vertices / r.source_vertices:.3f}), {r.triangles:>6} triangles, "
              f"deformation error {r.max_error_m * 1000:7.3f} mm ({100 * r.max_error_relative:5.2f} % of mouth, worst "
              f"{r.worst_shape}), neutral {r.neutral_error_m * 1000:6.3f} mm, posed {r.max_posed_error_m * 1000:6.3f} mm")
        levels.append(r.to_dict() | {"shape_errors_m": None, "posed_errors_m": None})
    return {"seconds": seconds, "levels": levels}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vertices", type=int, default=25_000)
    parser.add_argument("--shapes", type=int, default=15)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    big = make_head(args.vertices, args.shapes)
    print(f"generated head: {len(big.points)} vertices, {len(big.faces)} triangles, {len(big.shapes)} dense shapes")
    seconds, lods = timed_chain(big, LodOptions(mouth_width_m=0.05), args.repeats)
    figures = {"generated": describe("generated head", seconds, lods)}
    verdict = "ok" if seconds <= 5.0 else "OVER TARGET"
    print(f"  chain {seconds:.2f} s (median of {args.repeats}) [{verdict}]")
    sample = read_head(REPO / "sample_heads" / "mara.glb")
    seconds, lods = timed_chain(sample, LodOptions(), args.repeats)
    figures["sample"] = describe(f"sample head ({len(sample.points)} vertices)", seconds, lods)
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
