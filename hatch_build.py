"""Build the banded trajectory solver (``assetgen/trajectory/qp/banded.c``) into ``_banded.so``.

Plain C99 and libm, compiled with the C compiler Python was built with (``cc`` otherwise). Without a
compiler the package still installs and solves every line with Clarabel; ``assetgen solve`` says which
solver answered.
"""
from __future__ import annotations

import os
import shlex
import subprocess
import sys
import sysconfig
from pathlib import Path

from hatchling.builders.hooks.plugin.interface import BuildHookInterface

SOURCE = Path("assetgen/trajectory/qp/banded.c")
LIBRARY = SOURCE.with_name("_banded.so")


def build_library(root: Path, target: Path | None = None, clones: bool = True) -> Path | None:
    """``_banded.so`` (or ``target``); ``clones``: with its AVX2 clones where the platform has ifuncs (``banded.c``'s
    ``CLONES``), else, or where the compiler refuses them (a libc without ifuncs), without."""
    compiler = shlex.split(os.environ.get("CC") or sysconfig.get_config_var("CC") or "cc")
    target = target or root / LIBRARY
    base = [*compiler, "-O3", "-ffp-contract=off", "-std=c99", "-shared", "-fPIC", "-o", str(target), str(root / SOURCE), "-lm"]
    tried = [base, [*base, "-DASSETGEN_NO_CLONES"]] if clones else [[*base, "-DASSETGEN_NO_CLONES"]]
    for command in tried:
        try:
            subprocess.run(command, check=True, capture_output=True, text=True)
            return target
        except (OSError, subprocess.CalledProcessError) as error:
            detail = getattr(error, "stderr", "") or error
    print(f"assetgen: the banded solver was not built ({' '.join(command)}: {detail}); lines will be solved by Clarabel",
          file=sys.stderr)
    return None


class CustomBuildHook(BuildHookInterface):
    def initialize(self, version: str, build_data: dict) -> None:
        if self.target_name != "wheel":
            return
        built = build_library(Path(self.root))
        if built is not None:
            build_data["pure_python"] = False
            build_data["infer_tag"] = True
            build_data["artifacts"].append(str(LIBRARY))
            if version != "editable":
                build_data["force_include"][str(built)] = str(LIBRARY)


if __name__ == "__main__":  # `make` rebuilds the library in place when banded.c changes
    sys.exit(0 if build_library(Path(__file__).resolve().parent) else 1)
