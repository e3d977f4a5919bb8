# phasmid: `make demo` (the robot walks, recorded and evaluated) and `make test`.
# Each target first installs what is missing (scripts/setup.sh is idempotent and quiet).
VENV := .venv
BIN := $(VENV)/bin

.PHONY: setup demo test bench lint clean

setup:
	@scripts/setup.sh

demo: setup
	$(BIN)/phasmid demo

test:
	@scripts/setup.sh --test
	$(BIN)/python -m pytest -q $(PYTEST_ARGS)

# REFERENCE=<git revision>: also that revision, alternated with this one: walking loop, command to verdict, memory, Braitenberg loop
bench: setup
	$(BIN)/python benchmarks/run.py $(if $(REFERENCE),--reference $(REFERENCE))

lint: setup
	$(BIN)/ruff check .

clean:
	rm -rf runs .pytest_cache .ruff_cache
