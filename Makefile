# Quick start: `make demo` and `make test` each create .venv when missing,
# install the package (a regular, non-editable install) and run.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
SRC := $(shell find huminitive_env assets -type f -not -path "*/__pycache__/*" -not -name "*.so") pyproject.toml setup.py

.PHONY: demo test install bench clean

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip

# torch==2.13.0 first: it is the CPU build already on disk; anything else downloads CUDA.
$(STAMP): $(BIN)/python $(SRC)
	$(BIN)/pip install -q "torch==2.13.0"
	$(BIN)/pip install -q ".[plot,test]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	MUJOCO_GL=egl $(BIN)/huminitive demo --out runs/demo

test: $(STAMP)
	cd tests && MUJOCO_GL=egl ../$(BIN)/python -m pytest -q -p no:cacheprovider -n 2 --dist loadgroup .

bench: $(STAMP)
	$(BIN)/python bench/bench_arm.py
	$(BIN)/python bench/bench_env.py

clean:
	rm -rf $(VENV) build *.egg-info runs
