"""A re-bake's check of its inputs: N lines that each bring a recorded take (a file the size of a 16-bit mono
48 kHz WAV of SECONDS: only its digest is taken), hashed as `bake` keys them, without the output folder's
remembered stamps (every take read) and with them (one `stat` a take).

Run on demand:  python benchmarks/takes.py [--lines N] [--seconds S]
Prints the seconds of each and the ratio; the last line printed is a JSON object of the figures.
"""
from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lines", type=int, default=10000)
    parser.add_argument("--seconds", type=float, default=3.0, help="each take's length")
    args = parser.parse_args()
    from assetgen.batch.hashing import Digests, line_hash
    from assetgen.batch.job import LineJob
    from assetgen.batch.script import DEFAULTS

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        size = int(args.seconds * 48000) * 2
        jobs = []
        for k in range(args.lines):
            take = folder / f"l{k:05d}.wav"
            take.write_bytes(k.to_bytes(4, "little") * (size // 4))  # distinct bytes per take; only their digest is taken
            jobs.append(LineJob(f"l{k:05d}", "Hola.", "mara", dict(DEFAULTS), take, None))
        out = folder / "out"
        out.mkdir()
        os.sync()

        def check(digests: Digests | None) -> float:
            start = time.perf_counter()
            memo: dict = {}
            for job in jobs:
                line_hash(job, "head", memo, digests)
            return time.perf_counter() - start

        read = check(None)
        digests = Digests(out)
        check(digests)  # the first bake reads every take and remembers its stamp
        digests.save()
        stamped = check(Digests(out))
    megabytes = args.lines * size / 1e6
    print(f"{args.lines} takes ({megabytes:.0f} MB): every take read {read:.2f} s; by their remembered stamps {stamped:.2f} s "
          f"({read / stamped:.0f}x less)")
    print(json.dumps({"lines": args.lines, "megabytes": megabytes, "read_s": read, "stamped_s": stamped}))


if __name__ == "__main__":
    main()
