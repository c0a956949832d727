"""aeneas-ng at sentence level: one fragment per line of a plain text file, aligned to a WAV.

Runs inside the peer venv (set up by ``benchmarks/peers/aeneas_env.sh``), not the project's:

    benchmarks/.venv-aeneas/bin/python benchmarks/peers/aeneas_align.py TAKE.wav SENTENCES.txt --language eng

prints ``{"fragments": [{"text", "begin", "end"}, ...], "seconds": elapsed}`` (times in seconds). aeneas
synthesises each line with eSpeak NG, computes MFCCs of both waves (40 ms hop, its default) and aligns them with
DTW; the boundaries are its default "auto" adjustment, so the fragments tile the take: the first begins at 0
and each boundary lies somewhere in the pause before a sentence. ``--nonspeech-min S`` has aeneas cut
non-speech stretches of S seconds or more out of the fragments (``task_adjust_boundary_nonspeech_min=S``,
``..._nonspeech_string=REMOVE``), so a fragment begins where aeneas hears its speech start. ``seconds`` covers
the task's execution (audio decoding, synthesis, MFCC, DTW), not the interpreter's start.

Runtime configuration: ``tts=espeak-ng|ffmpeg_sample_rate=22050``. aeneas-ng 1.7.4 converts the espeak-ng
executable's 22.05 kHz output to its working rate (16 kHz by default) but writes the joined synthetic wave with
a 22.05 kHz header, which squeezes its time axis by 1.38 against the fragments' anchors and puts every
boundary 0.4-1.2 s late; working at 22.05 kHz leaves the synthetic audio unconverted. (Its other eSpeak path,
``tts=espeak`` through the C extension cew, gives the same boundaries but hangs when a task synthesises twice
in one process, as head/tail detection does.)
"""
from __future__ import annotations

import argparse
import json
import sys
import time

RCONF = "tts=espeak-ng|ffmpeg_sample_rate=22050"


def align(wav_path: str, text_path: str, language: str, nonspeech_min_s: float | None = None,
          rconf: str = RCONF) -> dict:
    from aeneas.executetask import ExecuteTask
    from aeneas.runtimeconfiguration import RuntimeConfiguration
    from aeneas.syncmap.fragment import SyncMapFragment
    from aeneas.task import Task

    config = f"task_language={language}|is_text_type=plain|os_task_file_format=json"
    if nonspeech_min_s is not None:
        config += (f"|task_adjust_boundary_nonspeech_min={nonspeech_min_s:.3f}"
                   "|task_adjust_boundary_nonspeech_string=REMOVE")
    task = Task(config_string=config)
    task.audio_file_path_absolute = wav_path
    task.text_file_path_absolute = text_path
    t0 = time.perf_counter()
    ExecuteTask(task, rconf=RuntimeConfiguration(rconf)).execute()
    elapsed = time.perf_counter() - t0
    fragments = [{"text": " ".join(f.text_fragment.lines), "begin": float(f.begin), "end": float(f.end)}
                 for f in task.sync_map_leaves(SyncMapFragment.REGULAR)]
    return {"fragments": fragments, "seconds": elapsed}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("wav")
    ap.add_argument("sentences", help="plain text, one sentence (fragment) per line")
    ap.add_argument("--language", default="eng", help="aeneas language code: eng, spa, ...")
    ap.add_argument("--nonspeech-min", type=float, default=None, metavar="S",
                    help="remove non-speech of S seconds or more from the fragments (default: keep)")
    ap.add_argument("--rconf", default=RCONF, help=f"aeneas runtime configuration (default {RCONF})")
    args = ap.parse_args(argv)
    json.dump(align(args.wav, args.sentences, args.language, args.nonspeech_min, args.rconf), sys.stdout)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
