"""What a line asks of its gestures (``GestureOptions``), from ``export --gestures`` or a script's ``gestures:``."""
from __future__ import annotations

from dataclasses import dataclass

from ..errors import ExportError

BLINK_RATES = (2.0, 60.0)  # blinks a minute a line may ask for


@dataclass(frozen=True)
class GestureOptions:
    """The gestures of a line.

    blink_rate : blinks a minute (people blink 10–25 times a minute in conversation; default 17)
    brows : brow raises on emphasis, stressed phrase ends and a question's end
    head : nods on stressed peaks and an idle sway of a few degrees
    gaze : small saccades of the eyes (off by default)
    seed : mixed with the line id: another seed gives the same line other (but as plausible) gestures
    """

    blink_rate: float = 17.0
    brows: bool = True
    head: bool = True
    gaze: bool = False
    seed: int = 0

    def to_dict(self) -> dict:
        return {"blink_rate": self.blink_rate, "brows": self.brows, "head": self.head, "gaze": self.gaze, "seed": self.seed}


def gesture_options(value, where: str = "gestures") -> GestureOptions | None:
    """``true`` (the defaults), ``false``/None (no gestures) or ``{blink_rate, brows, head, gaze, seed}``;
    ``ExportError`` naming ``where`` and the field for anything else."""
    if value is None or value is False:
        return None
    if value is True:
        return GestureOptions()
    if isinstance(value, GestureOptions):
        return value
    if not isinstance(value, dict):
        raise ExportError(f"{where}: {value!r} is not true, false or {{blink_rate, brows, head, gaze, seed}}")
    unknown = sorted(set(value) - {"blink_rate", "brows", "head", "gaze", "seed"})
    if unknown:
        raise ExportError(f"{where}/{unknown[0]}: not a gesture setting; use blink_rate, brows, head, gaze or seed")
    defaults = GestureOptions()
    rate = value.get("blink_rate", defaults.blink_rate)
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not BLINK_RATES[0] <= rate <= BLINK_RATES[1]:
        raise ExportError(f"{where}/blink_rate: {rate!r}; give blinks a minute between {BLINK_RATES[0]:g} and {BLINK_RATES[1]:g} "
                          "(people blink 10–25 times a minute as they talk)")
    flags = {}
    for name in ("brows", "head", "gaze"):
        flag = value.get(name, getattr(defaults, name))
        if not isinstance(flag, bool):
            raise ExportError(f"{where}/{name}: {flag!r}; give true or false")
        flags[name] = flag
    seed = value.get("seed", defaults.seed)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**32:
        raise ExportError(f"{where}/seed: {seed!r}; give a whole number from 0 to {2**32 - 1}")
    return GestureOptions(blink_rate=float(rate), seed=seed, **flags)
