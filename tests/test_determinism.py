"""The same inputs give the same bytes whatever the BLAS thread count or ``--jobs``, so a difference
between the parent's threaded BLAS and a worker's single thread shows on any machine, not only on the
CPU whose kernels happen to round differently."""
import os
import shutil
import subprocess
import sys

import pytest
from conftest import REPO

SCENE = REPO / "templates" / "scenes" / "cafe.yaml"
LINES = [line for line in (REPO / "templates" / "text" / "dialogue_es-MX.txt").read_text(encoding="utf-8").splitlines()
         if line and not line.startswith("#")]
ASSETGEN = [sys.executable, "-m", "assetgen"]


def run(args, threads: int, cwd=None):
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    env["OPENBLAS_NUM_THREADS"] = str(threads)
    done = subprocess.run([*ASSETGEN, *args], env=env, cwd=cwd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return done


def files(out):
    """Every output file's bytes (the digest cache holds file times, so it is left out)."""
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*"))
            if p.is_file() and p.name not in (".assetgen-digests.json", ".assetgen.lock")}


def differing(a: dict, b: dict) -> list[str]:
    return sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k))


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    folder = tmp_path_factory.mktemp("scene")
    shutil.copy(REPO / "sample_heads" / "mara.glb", folder / "mara.glb")
    (folder / "cafe.yaml").write_text(SCENE.read_text(encoding="utf-8").replace("../../sample_heads/mara.glb", "mara.glb"),
                                      encoding="utf-8")
    return folder / "cafe.yaml"


@pytest.fixture(scope="module")
def reference_bake(scene, tmp_path_factory):
    out = tmp_path_factory.mktemp("bake") / "threads1_jobs1"
    run(["bake", str(scene), "--out", str(out), "--jobs", "1"], threads=1)
    return files(out)


@pytest.mark.parametrize("threads,jobs", [(2, 1), (2, 2), (1, 2)])
def test_bake_bytes_do_not_depend_on_blas_threads_or_jobs(scene, reference_bake, tmp_path, threads, jobs):
    out = tmp_path / f"threads{threads}_jobs{jobs}"
    run(["bake", str(scene), "--out", str(out), "--jobs", str(jobs)], threads=threads)
    baked = files(out)
    assert len(baked) > 60 and not differing(reference_bake, baked)


@pytest.mark.parametrize("style", ["normal", "emphasis", "mumble"])
def test_export_bytes_do_not_depend_on_blas_threads(tmp_path, style):
    """Varied real lines, both bases, every shipped style, the head's basis too."""
    outputs = {}
    for threads in (1, 2):
        out = tmp_path / f"threads{threads}"
        for k, text in enumerate(LINES[:6]):
            basis = "pcs" if k % 3 == 2 else "visemes"
            run(["export", text, "--head", str(REPO / "sample_heads" / "mara.glb"), "--out", str(out), "--id", f"l{k}",
                 "--style", style, "--basis", basis, "--formats", "glb,usda,usdz"], threads=threads)
        run(["basis", str(REPO / "sample_heads" / "mara.glb"), "--out", str(out / "mara.basis.npz")], threads=threads)
        outputs[threads] = files(out)
    assert len(outputs[1]) >= 6 * 4 and not differing(outputs[1], outputs[2])
