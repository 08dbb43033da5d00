# Two commands on a fresh machine: `make demo` (the main job) and `make test`.
# Each creates the virtual environment .venv on first use and installs the project into it.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
OUT    ?= results

.PHONY: demo test test-fast test-all lint bench clean

$(BIN)/apf-highway: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev,ray,tune]'
	touch $@

# The main job: a small benchmark of every controller and the paper's figures, into results/.
demo: $(BIN)/apf-highway
	$(BIN)/apf-highway bench experiments/demo.toml --out $(OUT)/demo
	$(BIN)/apf-highway paper --out $(OUT)/paper

# Lint + the fast suite (maths, CLI, staged scenes, short episodes); long runs are marked slow.
test: $(BIN)/apf-highway
	$(BIN)/ruff check apf_highway tests experiments
	$(BIN)/python -m pytest -q

# The fast tier: lint, maths, CLI, staged scenes; no closed-loop episodes.
test-fast: $(BIN)/apf-highway
	$(BIN)/ruff check apf_highway tests experiments
	$(BIN)/python -m pytest -q -m "not episode and not slow"

test-all: $(BIN)/apf-highway
	$(BIN)/python -m pytest -q -m ''

# The README's full benchmarks (resumable; times in docs/results.md).
bench: $(BIN)/apf-highway
	$(BIN)/apf-highway bench experiments/highway.toml --out $(OUT)/highway
	$(BIN)/apf-highway bench experiments/kv_sweep.toml --out $(OUT)/kv_sweep
	$(BIN)/apf-highway bench experiments/other_envs.toml --out $(OUT)/other_envs
	$(BIN)/apf-highway bench experiments/racetrack.toml --out $(OUT)/racetrack
	$(BIN)/apf-highway bench experiments/crossing.toml --out $(OUT)/crossing
	$(BIN)/apf-highway bench experiments/crossing_long.toml --out $(OUT)/crossing_long
	$(BIN)/apf-highway bench experiments/oncoming_exit.toml --out $(OUT)/oncoming_exit
	$(BIN)/apf-highway bench experiments/learned.toml --out $(OUT)/learned
	$(BIN)/apf-highway bench experiments/every_env.toml --out $(OUT)/every_env
	$(BIN)/apf-highway bench experiments/u_turn_long.toml --out $(OUT)/u_turn_long
	$(BIN)/apf-highway bench experiments/multi_ego.toml --out $(OUT)/multi_ego

lint: $(BIN)/apf-highway
	$(BIN)/ruff check apf_highway tests experiments

clean:
	rm -rf $(VENV) $(OUT)
