# The README's two commands: `make demo` (the main job on the embedded data) and `make test`.
# Both create .venv on first use and are idempotent.
PYTHON ?= python3.11
VENV := .venv
# where pip finds torch: empty = the default index (on this project's machines pip takes the CPU
# wheel kept on disk); elsewhere pass TORCH_INDEX=https://download.pytorch.org/whl/cpu, or PyPI's
# default Linux build, with CUDA (several GB), is downloaded
TORCH_INDEX ?=
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test venv notebooks sync-notebooks clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip
	# CPU torch first: a plain `torch` requirement would otherwise pull a CUDA build.
	$(PY) -m pip install torch==2.13.0 $(if $(TORCH_INDEX),--index-url $(TORCH_INDEX))
	$(PY) -m pip install -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(PY) -m t2mlab demo

# pytest's exit code 5 (no tests collected) fails like any other (make exits 2), with a message
test: $(STAMP)
	$(PY) -m pytest; rc=$$?; if [ $$rc -eq 5 ]; then echo "pytest collected no tests (exit code 5): failing" >&2; fi; exit $$rc

notebooks: $(STAMP)
	$(VENV)/bin/jupyter lab notebooks/

# rebuild every NN_name.ipynb (no outputs) from its paired NN_name.py (the .py is the source)
sync-notebooks: $(STAMP)
	cd notebooks && for f in [0-9][0-9]_*.py; do \
	  ../$(VENV)/bin/jupytext --to ipynb --update "$$f" && \
	  ../$(VENV)/bin/jupyter nbconvert --clear-output --inplace "$${f%.py}.ipynb" || exit 1; done

clean:
	rm -rf $(VENV)  # the cache ($$T2MLAB_CACHE or ~/.cache/t2mlab) is shared by checkouts: `python -m t2mlab cache clean --all` empties it
