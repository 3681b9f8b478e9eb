# Two commands do all the set-up on a fresh clone:  make run   and   make test
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
PHOTO  := examples/data/astronaut.jpg

.PHONY: run test bench clean

$(BIN)/egodist: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test,bags,track,ros,ray,web]'
	touch $@

run: $(BIN)/egodist
	$(BIN)/egodist estimate $(PHOTO) --hfov 60 --out out/estimate.jsonl --csv out/estimate.csv --annotate out/annotated

test: $(BIN)/egodist
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/mypy
	$(BIN)/python -m pytest -q

bench: $(BIN)/egodist
	$(BIN)/python benchmarks/speed.py

clean:
	rm -rf $(VENV) out
