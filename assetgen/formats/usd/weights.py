"""The weights animation of a USD line: a SkelAnimation's blendShapeWeights time samples, in seconds."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import EditsError
from ..weights import WeightKeys


def read_weights(path: Path, channels: tuple[str, ...]) -> WeightKeys:
    from pxr import Tf, Usd, UsdSkel

    if not path.is_file():
        raise EditsError(f"{path}: file not found")
    try:
        stage = Usd.Stage.Open(str(path))
    except Tf.ErrorException as error:  # the parser's own words, on its last line
        reason = (str(error).strip().splitlines() or ["unreadable"])[-1].strip()
        raise EditsError(f"{path}: not a readable USD file ({reason}); re-export it") from None
    found = []
    for prim in stage.Traverse():
        if not prim.IsA(UsdSkel.Animation):
            continue
        anim = UsdSkel.Animation(prim)
        attr = anim.GetBlendShapeWeightsAttr()
        names = list(anim.GetBlendShapesAttr().Get() or [])
        samples = attr.GetTimeSamples() if attr else []
        if names and samples:
            found.append(((len(set(names) & set(channels)), len(samples)), names, attr, samples))
    if not found:
        raise EditsError(f"{path}: no SkelAnimation with blendShapeWeights time samples; export the shape keys animated")
    _, names, attr, samples = max(found, key=lambda f: f[0])
    query = Usd.AttributeQuery(attr)  # resolves where the value comes from once, not again at every sample
    values = [np.asarray(v, dtype=np.float64) for v in map(query.Get, samples)]
    if any(v.shape != (len(names),) for v in values):
        raise EditsError(f"{path}: {attr.GetPath()} holds samples of other than {len(names)} weights (its blendShapes); re-export it")
    start = stage.GetStartTimeCode() if stage.HasAuthoredTimeCodeRange() else 0.0
    times = (np.asarray(samples, dtype=np.float64) - start) / stage.GetTimeCodesPerSecond()
    held = stage.GetInterpolationType() == Usd.InterpolationTypeHeld
    return WeightKeys(tuple(str(n) for n in names), times, np.stack(values), interpolation="STEP" if held else "LINEAR")
