# Two commands set everything up on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-$(shell cksum pyproject.toml | cut -d' ' -f1)
OUT ?= out/demo

.PHONY: demo test sample-head benchmark clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	rm -f $(VENV)/.installed-* && touch $@

demo: $(STAMP)
	$(BIN)/assetgen inspect sample_heads/mara.glb
	$(BIN)/assetgen basis sample_heads/mara.glb --out $(OUT)/mara.basis.npz

test: $(STAMP)
	$(BIN)/python -m pytest $(PYTEST_ARGS)

sample-head: $(STAMP)
	$(BIN)/assetgen sample-head --out sample_heads

benchmark: $(STAMP)
	$(BIN)/python benchmarks/import_basis.py

clean:
	rm -rf $(VENV) out build dist .pytest_cache .hypothesis
