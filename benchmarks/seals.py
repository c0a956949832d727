"""Do the lips close at every /p b m/? The sample dialogue's lines baked in every shipped style, each GLB read
back (``formats.weights``) and its weights played at every bilabial key's time; the gap of
the head's lip pairs (``HeadContext.lips``) there, the widest pair's for each bilabial.

Prints, per style, the bilabials sealed (gap within the style's ``seal_gap_mm``, and below 1 mm), the median
and worst gap, with the seal rule off (``ExportOptions(seal=False)``: the solve as it was) and on.

Run on demand:  python benchmarks/seals.py [--head HEAD] [--lines N] [--styles normal,emphasis,mumble]
The last line printed is a JSON object of the figures. Target: every bilabial within its style's limit.
"""
from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from assetgen.formats import read_weights
from assetgen.head.context import prepare_head
from assetgen.line.export import export_line
from assetgen.line.options import ExportOptions
from assetgen.sample.text import sentences
from assetgen.speech import synthesize
from assetgen.targets.build import build_targets
from assetgen.targets.keys import PhonemeMap, viseme_keys
from assetgen.targets.presets import ConstraintPreset
from assetgen.targets.seals import bilabial_times, seal_gaps

REPO = Path(__file__).resolve().parent.parent
HEAD = REPO / "sample_heads" / "mara.glb"
STYLES = ("normal", "emphasis", "mumble")


def line_gaps(context, text: str, style: str, seal: bool, out: Path, line_id: str) -> np.ndarray:
    """(b,) the widest lip pair's gap at each bilabial key of one baked line, metres."""
    export_line(text, context, out, line_id, ExportOptions(formats=("glb",), style=style, seal=seal))
    preset = ConstraintPreset.load(style)
    keys, duration = viseme_keys(synthesize(text, "rules", "es-MX"), PhonemeMap.load("es-MX"), preset.weights)
    times = bilabial_times(build_targets(keys, duration, context.basis, preset))
    if not len(times):
        return np.zeros(0)
    keys = read_weights(out / f"{line_id}.glb", context.lips.names)  # as a player plays them (glTF's Hermite)
    return seal_gaps(keys.at(times), context.lips, keys.names).max(axis=1)


def summary(gaps: np.ndarray, limit_mm: float | None) -> dict:
    mm = gaps * 1000
    return {"bilabials": len(mm),
            "sealed_at_limit": None if limit_mm is None else round(float(np.mean(mm <= limit_mm + 1e-6)), 4),
            "below_1mm": round(float(np.mean(mm < 1.0)), 4), "median_mm": round(float(np.median(mm)), 3),
            "worst_mm": round(float(mm.max()), 3)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--head", type=Path, default=HEAD)
    parser.add_argument("--lines", type=int, default=None, help="the first N lines of the dialogue (default: all)")
    parser.add_argument("--styles", default=",".join(STYLES))
    args = parser.parse_args()
    context = prepare_head(args.head)
    lines = sentences()[: args.lines]
    lips = context.lips
    print(f"{args.head.name}: {len(lips)} lip pairs, {len(lines)} lines; the head's own B.M.P leaves "
          f"{lips.closed.max() * 1000:.3f} mm at its widest pair", flush=True)
    figures = {}
    with tempfile.TemporaryDirectory() as tmp:
        for style in args.styles.split(","):
            limit = ConstraintPreset.load(style).seal_gap_mm
            for seal in (False, True):
                started = time.perf_counter()
                gaps = np.concatenate([line_gaps(context, text, style, seal, Path(tmp), f"l{k}") for k, text in enumerate(lines)])
                entry = summary(gaps, limit)
                entry["seconds"] = round(time.perf_counter() - started, 2)
                figures[f"{style}_{'seal' if seal else 'no_seal'}"] = entry
                at_limit = "" if limit is None else f"{entry['sealed_at_limit'] * 100:5.1f}% within {limit:g} mm, "
                print(f"{style:>8} seal {'on ' if seal else 'off'}: {entry['bilabials']} bilabials, {at_limit}"
                      f"{entry['below_1mm'] * 100:5.1f}% below 1 mm; median {entry['median_mm']:.3f} mm, worst {entry['worst_mm']:.3f} mm "
                      f"({entry['seconds']:.1f} s)", flush=True)
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
