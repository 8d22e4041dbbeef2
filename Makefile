# Two commands do all the set-up on a fresh machine: `make certify` and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp

.PHONY: test test-slow test-all certify proofs simulations report-check bench lint typecheck docs clean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test]'
	@touch $(STAMP)

## the default suite (under ~10 minutes); slow tests are excluded
test: $(STAMP)
	HYPOTHESIS_PROFILE=ci $(BIN)/python -m pytest

## only the tests marked slow
test-slow: $(STAMP)
	$(BIN)/python -m pytest -m slow

test-all: $(STAMP)
	$(BIN)/python -m pytest -m ''

## certify the shipped Quad1D model end to end, re-check the certificate, print the status
## (exit 0 when the pipeline ran, whatever the verdict; the verdict is printed)
certify: $(STAMP)
	@$(BIN)/verify certify quad1d --gain paper_clf --out proofs/quad1d.json; rc=$$?; \
	  if [ $$rc -eq 2 ] || [ $$rc -gt 3 ]; then exit $$rc; fi
	@$(BIN)/verify check proofs/quad1d.json; rc=$$?; \
	  if [ $$rc -eq 2 ] || [ $$rc -gt 3 ]; then exit $$rc; fi
	@$(BIN)/verify report proofs/quad1d.json --out reports/quad1d

## closed-loop runs of every controller on both cases, for the report's controller section
simulations: $(STAMP)
	$(BIN)/python bench/simulations.py --out reports/simulations.json
	$(BIN)/verify report proofs/quad1d.json --out reports/quad1d

## render the report in headless Chromium (installs Debian's chromium if missing; not part of CI)
report-check: $(STAMP)
	@test -x /usr/bin/chromium || (apt-get update && apt-get install -y chromium)
	$(BIN)/python -m pytest -m browser tests/report

## the other shipped certificates (FMPC terminal set, paper configuration, direct baseline, tight
## configurations, the levitation model and the two-link arm)
proofs: $(STAMP)
	$(BIN)/verify certify quad1d --gain fmpc --out proofs/quad1d_fmpc.json
	$(BIN)/verify certify quad1d --config paper --out proofs/quad1d_paper.json
	$(BIN)/verify certify quad1d --config tight --out proofs/quad1d_tight.json
	$(BIN)/verify certify aircraft --config tight --gain lmi_k0.1 --out proofs/aircraft_tight.json
	$(BIN)/verify certify quad1d --method direct --out proofs/quad1d_direct.json
	$(BIN)/verify certify maglev --out proofs/maglev.json
	$(BIN)/verify certify arm2 --epsilon-rule first --out proofs/arm2.json

bench: $(STAMP)
	$(BIN)/python bench/bench_regions.py
	$(BIN)/python bench/bench_milp.py
	$(BIN)/python bench/bench_level.py
	$(BIN)/python bench/bench_errorbound.py
	$(BIN)/python bench/bench_direct.py
	$(BIN)/python bench/bench_control.py

## the documentation site (Sphinx; warnings are errors) into docs/_build/html
docs: $(STAMP)
	$(BIN)/python -m pip install -q -e '.[docs]'
	$(BIN)/python -m sphinx -W --keep-going -b html docs docs/_build/html

typecheck: $(STAMP)
	$(BIN)/python -m pip install -q mypy
	$(BIN)/python -m mypy verify

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis build *.egg-info
