"""Other aligners, for comparison in the alignment benchmark. Each runs in its own environment and is called
through a subprocess, so the project's venv needs none of their dependencies.

aeneas-ng (eSpeak NG + MFCC + DTW, sentence level): set up with ``bash benchmarks/peers/aeneas_env.sh``
(apt packages espeak-ng libespeak-ng-dev festival-dev libestools-dev ffmpeg, venv benchmarks/.venv-aeneas).
"""
from __future__ import annotations

import json
import os
import subprocess
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
AENEAS_VENV = Path(os.environ.get("AENEAS_VENV", HERE.parent / ".venv-aeneas"))
AENEAS_SCRIPT = HERE / "aeneas_align.py"
AENEAS_TIMEOUT_S = 600
LANGUAGES = {"eng": "eng", "en": "eng", "en-US": "eng", "spa": "spa", "es": "spa", "es-MX": "spa", "es-419": "spa"}

last_seconds: float | None = None  # aeneas's own time for the last call (execution only, not process start)


def aeneas_python() -> Path | None:
    """The peer venv's python, or None when it is not set up."""
    py = AENEAS_VENV / "bin" / "python"
    return py if py.is_file() else None


def aeneas_sentences(wav: bytes, sentences: list[str], language: str,
                     nonspeech_min_s: float | None = None) -> list[tuple[float, float]] | None:
    """(begin, end) in seconds of each sentence in ``wav`` as aeneas-ng aligns them (one fragment per
    sentence), or None, with the reason printed, when the peer venv is absent or aeneas fails.
    ``language``: an aeneas code ("eng", "spa") or a locale ("en-US", "es-MX"). By default the fragments tile
    the take (the first begins at 0, each boundary falls in the pause before a sentence); with
    ``nonspeech_min_s`` aeneas removes non-speech of that length or more, so a fragment begins at its speech."""
    global last_seconds
    py = aeneas_python()
    if py is None:
        print(f"aeneas: no peer venv at {AENEAS_VENV} (set it up: bash benchmarks/peers/aeneas_env.sh)")
        return None
    lang = LANGUAGES.get(language, language)
    lines = [" ".join(s.split()) for s in sentences]
    if not all(lines):
        raise ValueError("aeneas_sentences: an empty sentence")
    extra = [] if nonspeech_min_s is None else ["--nonspeech-min", f"{nonspeech_min_s:g}"]
    with tempfile.TemporaryDirectory(prefix="aeneas-") as tmp:
        wav_path, text_path = Path(tmp) / "take.wav", Path(tmp) / "sentences.txt"
        wav_path.write_bytes(wav)
        text_path.write_text("\n".join(lines) + "\n", encoding="utf-8")
        env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
        try:
            cmd = [str(py), str(AENEAS_SCRIPT), str(wav_path), str(text_path), "--language", lang, *extra]
            proc = subprocess.run(cmd, check=False, capture_output=True, text=True, timeout=AENEAS_TIMEOUT_S, env=env, cwd=tmp)
        except subprocess.TimeoutExpired:
            print(f"aeneas: timed out after {AENEAS_TIMEOUT_S} s")
            return None
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
        print(f"aeneas: failed (exit {proc.returncode}): " + " | ".join(tail))
        return None
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    fragments = result["fragments"]
    if len(fragments) != len(lines):
        print(f"aeneas: {len(fragments)} fragments for {len(lines)} sentences")
        return None
    last_seconds = float(result["seconds"])
    return [(float(f["begin"]), float(f["end"])) for f in fragments]
