# Two commands set everything up on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-$(shell cksum pyproject.toml | cut -d' ' -f1)
OUT ?= out/demo

JS_STAMP := tests/js/node_modules/.package-lock.json
SOLVER := assetgen/trajectory/qp/_banded.so

.PHONY: demo test test-fast sample-head benchmark clean js-tools blender-tools

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	rm -f $(VENV)/.installed-* && touch $@

demo: $(STAMP) $(SOLVER) js-tools
	$(BIN)/assetgen inspect sample_heads/mara.glb
	$(BIN)/assetgen basis sample_heads/mara.glb --out $(OUT)/mara.basis.npz
	$(BIN)/assetgen export "Hola, ¿cómo estás?" --head sample_heads/mara.glb --out $(OUT) --id hola --formats glb,usdz --backend espeak
	$(BIN)/assetgen validate $(OUT)/hola.glb $(OUT)/hola.usdz
	$(BIN)/assetgen preview $(OUT)/hola.report.json --out $(OUT)/preview
	$(BIN)/assetgen bake templates/scenes/cafe.yaml --out $(OUT)/cafe --allow-outside --flat-timeline
	@echo "open $(OUT)/hola.glb (three.js / Babylon / Blender) or $(OUT)/hola.usdz (usdview / Quick Look); the curves are in $(OUT)/hola.report.json"
	@echo "the café scene: $(OUT)/cafe/dialogue.usda (usdview: every line back to back under /Timeline; dialogue.flat.usdc for Blender), $(OUT)/cafe/heads/mara.glb (every line as a clip; bake with --target unreal or godot3 for files an engine imports alone), $(OUT)/cafe/lines/*/, $(OUT)/cafe/manifest.json"
	@echo "look at the line: $(OUT)/preview/hola.curves.png, hola.sheet.png and hola.mp4"

# The Khronos glTF validator (npm) for the exporter tests; without npm those tests skip (never in CI).
$(JS_STAMP): tests/js/package-lock.json
	@if command -v npm >/dev/null; then npm ci --prefix tests/js --no-audit --no-fund --loglevel=error; \
	else echo "npm not found: glTF validator tests will be skipped"; fi

js-tools: $(JS_STAMP)

# Blender as a Python module (bpy, CPython 3.11 only, ~1 GB) in its own environment, for the Blender consumer
# tests; without python3.11 those tests skip (never in CI).
BLENDER_STAMP := tests/blender/.venv/.installed-$(shell cksum tests/blender/requirements.txt | cut -d' ' -f1)
$(BLENDER_STAMP): tests/blender/requirements.txt
	@if command -v python3.11 >/dev/null; then python3.11 -m venv tests/blender/.venv && \
	tests/blender/.venv/bin/python -m pip install --quiet -r tests/blender/requirements.txt && \
	rm -f tests/blender/.venv/.installed-* && touch $@; \
	else echo "python3.11 not found: Blender consumer tests will be skipped"; fi

blender-tools: $(BLENDER_STAMP)

# the banded trajectory solver, rebuilt in place when its C source changes (pip install builds it too)
$(SOLVER): assetgen/trajectory/qp/banded.c $(STAMP)
	$(BIN)/python hatch_build.py

test: $(STAMP) $(SOLVER) js-tools blender-tools
	$(BIN)/python -m pytest $(PYTEST_ARGS)

# everything but the real consumers (Blender, Godot, Festival, node): the quick loop while editing
test-fast: $(STAMP) $(SOLVER)
	$(BIN)/python -m pytest -m "not slow" $(PYTEST_ARGS)

sample-head: $(STAMP)
	$(BIN)/assetgen sample-head --out sample_heads

benchmark: $(STAMP)
	$(BIN)/python benchmarks/import_basis.py

clean:
	rm -rf $(VENV) out build dist .pytest_cache .hypothesis $(SOLVER)
