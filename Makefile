# Two commands on a fresh machine: `make demo` (the main job) and `make test`.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
OUT    ?= results

.PHONY: demo test lint clean

$(BIN)/apf-highway: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $@

demo: $(BIN)/apf-highway
	$(BIN)/apf-highway demo --out $(OUT)

test: $(BIN)/apf-highway
	$(BIN)/ruff check apf_highway tests experiments
	$(BIN)/python -m pytest -q

lint: $(BIN)/apf-highway
	$(BIN)/ruff check apf_highway tests experiments

clean:
	rm -rf $(VENV) $(OUT)
