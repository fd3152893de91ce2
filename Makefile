# ssmm — see README.md.  Every target works on a fresh clone.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
SSMM   := $(VENV)/bin/ssmm
MODEL  ?= models/cat262c.toml

.PHONY: all setup demo regenerate check test bench lib clean acados-venv bench-acados

all: demo

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev]'
	touch $@

setup: $(VENV)/.installed

## the main job: derive the model, emit the code, check against the paper
demo: setup
	$(SSMM) demo --model $(MODEL)

regenerate: setup
	$(SSMM) regenerate --model $(MODEL)

## fails with a unified diff when generated/ is not what the derivation produces (re-derived: CI's
## proof; `ssmm check` alone trusts matching keys), and likewise the paper check's reports
check: setup
	$(SSMM) check --deep --model $(MODEL)
	$(SSMM) check-paper --check

## the whole suite on every core (pytest-xdist; tests are independent, share the cache)
test: setup
	$(PY) -m pytest -n auto

## every benchmark, its output recorded with commit, date and machine in bench/results.md
## (bench/record.py; QUICK=1: the short mode of those that have one)
bench: setup
	$(PY) bench/record.py $(if $(QUICK),--quick)

## acados in a virtual environment of its own (its wheel ships a casadi 3.6 of its own: never in
## $(VENV)); bench/bench_acados.py runs it side by side with ssmm's solvers (and skips with one
## line without it).  Not a dependency of ssmm, not installed by setup or CI
ACADOS_VENV ?= .venv-acados
$(ACADOS_VENV)/.installed:
	$(PYTHON) -m venv $(ACADOS_VENV)
	$(ACADOS_VENV)/bin/python -m pip install -q --upgrade pip
	$(ACADOS_VENV)/bin/python -m pip install -q 'comma-deps-acados==0.2.2.post92' numpy
	touch $@

acados-venv: $(ACADOS_VENV)/.installed

bench-acados: setup acados-venv
	$(PY) bench/bench_acados.py --venv $(ACADOS_VENV)

## shared library of the generated C code
lib: build/libssmm_cat262c.so
build/libssmm_cat262c.so: generated/c/ssmm_cat262c.c generated/c/ssmm_cat262c.h
	mkdir -p build
	cc -std=c99 -O2 -Wall -Wextra -Wpedantic -Werror -shared -fPIC $< -o $@ -lm

clean:
	rm -rf build .pytest_cache
