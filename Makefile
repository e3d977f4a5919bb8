# phasmid: `make demo` (the robot walks, recorded and evaluated) and `make test`.
# Each target first installs what is missing (scripts/setup.sh is idempotent and quiet).
VENV := .venv
BIN := $(VENV)/bin

.PHONY: setup demo test bench fuzz terrain paper lint clean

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
	$(BIN)/python scripts/figures.py

# 100,000 generated payloads on the keys each deployment reads from the bus, per layer and packed,
# lockstep and realtime (tests/fuzz_harness.py); the docs' fuzz figures from results/fuzz.json
fuzz:
	@scripts/setup.sh --test
	cd tests && ../$(BIN)/python fuzz_harness.py --out ../runs/fuzz --results ../results/fuzz.json $(FUZZ_ARGS); \
	  status=$$?; cd .. && $(BIN)/python scripts/figures.py; exit $$status

# The body on uneven ground and with legs lost: ~50 judged runs, one table (tests/terrain_profile.py);
# the docs' terrain figures from results/terrain.json
terrain: setup
	$(BIN)/python tests/terrain_profile.py --out runs/terrain --results results/terrain.json $(TERRAIN_ARGS); \
	  status=$$?; $(BIN)/python scripts/figures.py; exit $$status

# The paper's experiments with the CPG and Cruse, and CPG Local's drift: ~19 judged runs (tests/paper_profile.py);
# the docs' figures of these runs from results/paper.json
paper: setup
	$(BIN)/python tests/paper_profile.py --out runs/paper --results results/paper.json $(PAPER_ARGS); \
	  status=$$?; $(BIN)/python scripts/figures.py; exit $$status

lint: setup
	$(BIN)/ruff check .

clean:
	rm -rf runs .pytest_cache .ruff_cache
