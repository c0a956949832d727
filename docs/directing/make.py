"""The README's before/after pictures of each direction: the same line baked without and with it, its curves
plotted by ``assetgen preview``, side by side. Run from the repository: ``python docs/directing/make.py``."""
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from PIL import Image, ImageDraw, ImageFont

REPO = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
HEAD = REPO / "sample_heads" / "mara.glb"
TEXT = "Te lo juro por mi madre."

CASES = {  # name: (text before, text after, extra flags before, extra flags after)
    "emphasis": ("Ahí está la mamá de Rosa.", 'Ahí está la <emphasis level="strong">mamá</emphasis> de Rosa.', [], []),
    "break": (TEXT, 'Te lo juro <break time="500ms"/> por mi madre.', [], []),
    "pins": (TEXT, TEXT, [], ["--pins", "PINS"]),
    "intensity": (TEXT, TEXT, [], ["--intensity", "1.5"]),
    "seal": ("Papá, pan y mamá.", "Papá, pan y mamá.", ["--style", "mumble", "--no-seal"], ["--style", "mumble"]),
}
PINS = [{"at": {"word": 2, "phone": "u"}, "viseme": "B.M.P", "weight": 1.0},
        {"from": {"word": 1, "phone": "o", "where": "start"}, "to": {"word": 1, "phone": "o", "where": "end"}, "viseme": "A",
         "weight": 0.6}]


def bake(text: str, flags: list[str], out: Path) -> Path:
    subprocess.run([sys.executable, "-m", "assetgen", "export", text, "--head", str(HEAD), "--out", str(out), "--id", "line",
                    "--formats", "glb", *flags], check=True, capture_output=True)
    subprocess.run([sys.executable, "-m", "assetgen", "preview", str(out / "line.report.json"), "--out", str(out / "preview"),
                    "--only", "curves"], check=True, capture_output=True)
    return out / "preview" / "line.curves.png"


def side_by_side(before: Path, after: Path, labels: tuple[str, str], target: Path) -> None:
    images = [Image.open(p).convert("RGB") for p in (before, after)]
    scale = 0.5
    images = [im.resize((int(im.width * scale), int(im.height * scale)), Image.LANCZOS) for im in images]
    sheet = Image.new("RGB", (sum(im.width for im in images), max(im.height for im in images) + 28), "white")
    x = 0
    draw = ImageDraw.Draw(sheet)
    import matplotlib

    font = ImageFont.truetype(str(Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"), 14)
    for image, label in zip(images, labels):
        sheet.paste(image, (x, 28))
        draw.text((x + 10, 6), label, fill="black", font=font)
        x += image.width
    sheet.save(target, optimize=True)


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        pins = tmp / "pins.json"
        pins.write_text(json.dumps(PINS))
        for name, (before_text, after_text, before_flags, after_flags) in CASES.items():
            after_flags = [str(pins) if f == "PINS" else f for f in after_flags]
            before = bake(before_text, before_flags, tmp / name / "before")
            after = bake(after_text, after_flags, tmp / name / "after")
            side_by_side(before, after, (f"before: {before_text} {' '.join(before_flags)}",
                                         f"after: {after_text} {' '.join(f if f != str(pins) else 'pins.json' for f in after_flags)}"),
                         HERE / f"{name}.png")
            print(f"wrote {HERE / f'{name}.png'}")


if __name__ == "__main__":
    main()
