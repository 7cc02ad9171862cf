# The README's two commands: `make demo` (the main job on the embedded data) and `make test`.
# Both create .venv on first use and are idempotent.
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test venv notebooks sync-notebooks clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip
	# CPU torch first: a plain `torch` requirement would otherwise pull a CUDA build.
	$(PY) -m pip install torch==2.13.0
	$(PY) -m pip install -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(PY) -m t2mlab demo

test: $(STAMP)
	$(PY) -m pytest

notebooks: $(STAMP)
	$(VENV)/bin/jupyter lab notebooks/

# rebuild every NN_name.ipynb (no outputs) from its paired NN_name.py
sync-notebooks: $(STAMP)
	cd notebooks && ../$(VENV)/bin/jupytext --sync [0-9][0-9]_*.py

clean:
	rm -rf $(VENV) .t2mlab-cache
