# phasmid: `make demo` (the robot walks, recorded and evaluated) and `make test`.
# Each target first installs what is missing (scripts/setup.sh is idempotent and quiet).
VENV := .venv
BIN := $(VENV)/bin

.PHONY: setup demo test bench fuzz terrain lint clean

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

# 100,000 generated payloads on every consumed key of a lockstep and a realtime run (tests/fuzz_harness.py)
fuzz:
	@scripts/setup.sh --test
	cd tests && ../$(BIN)/python fuzz_harness.py --out ../runs/fuzz $(FUZZ_ARGS)

# The body on uneven ground and with legs lost: ~50 judged runs, one table (tests/terrain_profile.py)
terrain: setup
	$(BIN)/python tests/terrain_profile.py --out runs/terrain $(TERRAIN_ARGS)

lint: setup
	$(BIN)/ruff check .

clean:
	rm -rf runs .pytest_cache .ruff_cache
