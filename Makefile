# Two-command quick start: `make run` and `make test` build .venv themselves.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed-$(shell cat pyproject.toml | sha1sum | cut -c1-12)
SCENE   ?= configs/granular_cooling_2d.yaml
OUT     ?= out.h5

.PHONY: run test venv bench clean

# The stamp is keyed on pyproject.toml, so a changed dependency list always reinstalls.
$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[dev,plot]'
	rm -f $(VENV)/.installed-* && touch $@

venv: $(STAMP)

run: $(STAMP)
	$(BIN)/hsim run $(SCENE) --out $(OUT) --summary-json summary.json --plot energy.png

test: $(STAMP)
	$(BIN)/python -m pytest -q -x -p no:cacheprovider -n 2 --dist loadfile --durations=15

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_edmd.py --quick

clean:
	rm -rf $(VENV) out.h5 summary.json energy.png
