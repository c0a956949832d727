"""Babylon.js (@babylonjs/core + @babylonjs/loaders, headless Chromium) as a consumer beside three.js: it loads the
exported GLB and plays each morph target's influence at given times as the glTF spec says, CUBICSPLINE with the
file's tangents; it decodes meshopt, quantized data and WebP itself, so a web avatar plays compressed as it came.

``spec_weights`` samples a file's weights animation by hand (pygltflib, glTF 2.0 Appendix C), for every consumer test."""
import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pygltflib
import pytest
from conftest import REPO
from test_validate import JS, need_js_package

from assetgen.line.export import export_line
from assetgen.line.options import ExportOptions

pytestmark = pytest.mark.slow  # a real consumer in its own process: `make test-fast` leaves it out

CHROMIUM = "/usr/bin/chromium"


def spec_weights(path: Path, times) -> dict[str, np.ndarray]:
    """{node name: (len(times), targets) weights} of the first animation's weight channels, as glTF 2.0 plays them:
    LINEAR between keys, CUBICSPLINE by the Hermite formula with the keys' tangents (in units per second), held
    at the first and last keys outside them."""
    gltf = pygltflib.GLTF2().load(str(path))
    blob = gltf.binary_blob()

    def accessor(index: int) -> np.ndarray:
        a = gltf.accessors[index]
        view = gltf.bufferViews[a.bufferView]
        return np.frombuffer(blob, np.float32, a.count * {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[a.type],
                             (view.byteOffset or 0) + (a.byteOffset or 0)).astype(np.float64)

    grid = np.asarray(times, float)
    out = {}
    animation = gltf.animations[0]
    for channel in animation.channels:
        if channel.target.path != "weights":
            continue
        sampler = animation.samplers[channel.sampler]
        t, output = accessor(sampler.input), accessor(sampler.output)
        g = np.clip(grid, t[0], t[-1])
        if sampler.interpolation == "LINEAR":
            v = output.reshape(len(t), -1)
            values = np.stack([np.interp(g, t, v[:, c]) for c in range(v.shape[1])], axis=1)
        else:
            keys = output.reshape(len(t), 3, -1)
            a, v, b = keys[:, 0], keys[:, 1], keys[:, 2]
            k = np.clip(np.searchsorted(t, g, side="right") - 1, 0, len(t) - 2)
            td = (t[k + 1] - t[k])[:, None]
            s = (g - t[k])[:, None] / td
            values = ((2 * s**3 - 3 * s**2 + 1) * v[k] + td * (s**3 - 2 * s**2 + s) * b[k] + (-2 * s**3 + 3 * s**2) * v[k + 1]
                      + td * (s**3 - s**2) * a[k + 1])
        out[gltf.nodes[channel.target.node].name] = values
    return out


def babylon_plays(path: Path, times) -> dict:
    """What Babylon.js plays (tests/js/babylon_probe.mjs): {"meshes": {name: {"names", "values"}}, "materials",
    "textures", "animations", "errors"}."""
    return browser_plays("babylon_probe.mjs", "@babylonjs/loaders", path, times)


def browser_plays(probe: str, package: str, path: Path, times) -> dict:
    """What a probe of tests/js (needing the npm ``package``) printed for ``path`` played in headless Chromium at
    ``times``, with no page or console errors."""
    node = need_js_package(package)
    if not Path(CHROMIUM).exists():
        if os.environ.get("CI"):
            pytest.fail("chromium is missing in CI: apt-get install chromium")
        pytest.skip("chromium not installed (apt-get install chromium)")
    run = subprocess.run([node, str(JS / probe), str(path), *(f"{t:.9f}" for t in times), "--chromium", CHROMIUM],
                         capture_output=True, text=True, timeout=240)
    assert run.stdout, run.stderr[-2000:]
    result = json.loads(run.stdout)
    assert not result["errors"], result["errors"]
    return result


def image_textures(result: dict) -> list[dict]:
    """The file's textures among Babylon's (not its BRDF lookup or morph target textures)."""
    return [t for t in result["textures"] if t["name"] and not t["name"].startswith(("data:", "Morph texture"))]


@pytest.mark.parametrize("interpolation", ["cubic", "linear"])
def test_babylon_plays_the_spec_values(tmp_path, interpolation):
    report = export_line("Hola, ¿cómo estás? Mamá come mangos con pan.", REPO / "sample_heads" / "mara.glb", tmp_path, "line",
                         ExportOptions(formats=("glb",), interpolation=interpolation))
    times = np.linspace(0.0, report["duration"], 61)
    played = babylon_plays(tmp_path / "line.glb", times)
    assert played["animations"] == ["line"]
    (name, expected), = spec_weights(tmp_path / "line.glb", times).items()
    mesh = played["meshes"][name]
    assert mesh["names"][: len(report["channels"])] == report["channels"]
    assert expected.max() > 0.5
    assert np.abs(np.array(mesh["values"]) - expected).max() <= 1e-5  # float32 keys: CUBICSPLINE with its tangents
