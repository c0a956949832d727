#!/usr/bin/env bash
# Set up the aeneas-ng peer (eSpeak NG + MFCC + DTW forced aligner) in its own venv:
#   benchmarks/.venv-aeneas   (run as root for the apt step, or with the packages already installed)
# Idempotent: installs only the Debian packages that are missing, reuses the venv when aeneas already imports.
#
# Build deps (from aeneas-ng's setup.py): its C extensions link libespeak-ng (cew), libFestival and
# libestools/estbase/eststring (cfw, always built on Linux), and numpy's headers (cdtw, cmfcc).
# At run time it calls ffmpeg/ffprobe to read audio and espeak-ng to synthesise the text.
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
VENV="${AENEAS_VENV:-$HERE/../.venv-aeneas}"
PY="${AENEAS_PYTHON:-/usr/bin/python3}"
AENEAS_SPEC="${AENEAS_SPEC:-aeneas-ng==1.7.4}"

APT_PACKAGES=(build-essential python3-dev python3-venv ffmpeg espeak-ng libespeak-ng-dev festival-dev libestools-dev)

missing=()
for p in "${APT_PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
    echo "installing: ${missing[*]}"
    if [[ $(id -u) -ne 0 ]]; then SUDO=sudo; else SUDO=; fi
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

check() {
    "$VENV/bin/python" - <<'PY'
import shutil, sys
import aeneas.globalfunctions as gf
from aeneas.diagnostics import Diagnostics
from aeneas.runtimeconfiguration import RuntimeConfiguration
from aeneas.textfile import TextFile, TextFragment
from aeneas.ttswrappers.espeakngttswrapper import ESPEAKNGTTSWrapper

errors = []
for name in ("cdtw", "cmfcc", "cew"):
    if not getattr(gf, "can_run_c_extension")(name):
        errors.append(f"C extension {name} not importable")
for tool in ("ffmpeg", "ffprobe", "espeak-ng"):
    if shutil.which(tool) is None:
        errors.append(f"{tool} not on PATH")
if Diagnostics.check_ffprobe() or Diagnostics.check_ffmpeg() or Diagnostics.check_tools():
    errors.append("aeneas diagnostics failed (ffprobe/ffmpeg/tools)")
# espeak-ng speaks through the C extension (cew) and through the executable
tf = TextFile()
tf.add_fragment(TextFragment(language="eng", lines=["check"], filtered_lines=["check"]))
for cew in (True, False):
    rc = RuntimeConfiguration(f"tts=espeak-ng|cew={cew}")
    import tempfile, os
    fd, out = tempfile.mkstemp(suffix=".wav"); os.close(fd)
    try:
        anchors, _, _ = ESPEAKNGTTSWrapper(rconf=rc).synthesize_multiple(tf, out)
        if not anchors:
            errors.append(f"espeak-ng synthesis (cew={cew}) returned nothing")
    except Exception as e:  # noqa: BLE001
        errors.append(f"espeak-ng synthesis (cew={cew}) failed: {e}")
    finally:
        os.unlink(out)
if errors:
    print("aeneas check FAILED:\n  " + "\n  ".join(errors)); sys.exit(1)
import importlib.metadata as md
print(f"aeneas-ng {md.version('aeneas-ng')} ok: cdtw cmfcc cew, ffmpeg, espeak-ng")
PY
}

if [[ -x "$VENV/bin/python" ]] && check >/dev/null 2>&1; then
    check
    exit 0
fi

[[ -x "$VENV/bin/python" ]] || "$PY" -m venv "$VENV"
"$VENV/bin/python" -m pip install -q --upgrade pip setuptools wheel
"$VENV/bin/python" -m pip install -q numpy
# aeneas-ng's build needs numpy's headers; build it against the venv's numpy (AENEAS_WITH_CEW is on by default)
AENEAS_USE_ESPEAKNG=True "$VENV/bin/python" -m pip install -q --no-build-isolation "$AENEAS_SPEC"
check
