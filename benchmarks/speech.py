"""Speech front-end speed: the rules backend in lines/s and eSpeak NG as a multiple of real time.

Run on demand:  python benchmarks/speech.py [--lines N]
The last line printed is a JSON object of the figures. Targets: rules ≥ 2,000 lines/s; espeak ≥ 50× real time.
"""
from __future__ import annotations

import argparse
import json
import time

from assetgen.speech import synthesize

LINES = ["Hola, ¿cómo estás?", "Buenos días, señora López; ¿ya desayunó?", "En 1987 llegamos a Oaxaca con dos maletas.",
         "No sé si mañana llueva, pero llevaré el paraguas.", "¡Qué gusto verte! Pasa, la casa es tuya.",
         "El tren de Chihuahua sale a las 10:30 de la noche.", "Xochimilco queda lejos, mejor tomamos un taxi.",
         "Dile a Enrique que el perro se comió la tortilla."]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lines", type=int, default=4000)
    args = parser.parse_args()
    texts = [LINES[k % len(LINES)] for k in range(args.lines)]
    started = time.perf_counter()
    for text in texts:
        synthesize(text, backend="rules")
    rules_lps = len(texts) / (time.perf_counter() - started)
    print(f"rules: {rules_lps:,.0f} lines/s ({len(texts)} lines)")
    figures = {"rules_lines_per_s": rules_lps}
    try:
        synthesize("hola", backend="espeak")  # load the engine once
        audio_s, started = 0.0, time.perf_counter()
        for text in texts[:200]:
            audio_s += synthesize(text, backend="espeak").duration
        elapsed = time.perf_counter() - started
        figures["espeak_times_real_time"] = audio_s / elapsed
        print(f"espeak: {audio_s / elapsed:,.0f}× real time ({audio_s:.1f} s of speech in {elapsed:.2f} s)")
    except Exception as error:  # the optional extra may be missing
        print(f"espeak: not measured ({error})")
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
