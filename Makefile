# zswarm: the two commands of the README's Quick start, and a few helpers.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
WHEELS := $(VENV)/wheels

.PHONY: demo test hil containers lint bench docs clean

$(PY):
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else 1)' 2>/dev/null || { \
	  echo "zswarm needs Python >= 3.11 as '$(PYTHON)' (found: $$($(PYTHON) --version 2>&1 || echo none))." >&2; \
	  echo "Install python3.11 (Debian: apt install python3 python3-venv) or run: make PYTHON=/path/to/python3.11" >&2; \
	  exit 1; }
	@$(PYTHON) -c 'import venv, ensurepip' 2>/dev/null || { \
	  echo "'$(PYTHON)' has no venv/ensurepip module. On Debian: apt install python3-venv" >&2; exit 1; }
	$(PYTHON) -m venv $(VENV)

# Every dependency is fetched once into a wheelhouse, then installed from it alone: the packaging
# test installs zswarm into fresh environments from the same wheels, offline, in seconds.
$(STAMP): $(PY) pyproject.toml
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip wheel --quiet --wheel-dir $(WHEELS) 'setuptools>=77' '.[dev]'
	rm -rf $(WHEELS)/zswarm-*.whl build  # zswarm itself is installed editable, not from its wheel
	$(PY) -m pip install --quiet --no-index --find-links $(WHEELS) -e '.[dev]'
	@touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/zswarm demo

test: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/python tools/typecheck.py
	$(VENV)/bin/python -m pytest -q

# Hardware-in-the-loop on Linux SocketCAN: this kernel's vcan (root), or a QEMU VM built from Debian's
# packages (kernel, busybox, cached in .cache/hil; installing the packages needs root). docs/hil.md
hil: $(STAMP)
	$(VENV)/bin/zswarm hil --cache .cache/hil --out results/hil

# The images built with podman (a base made from Debian's packages where no registry can be pulled from)
# and the swarm run as containers, checked, then removed (needs root here). docs/containers.md
containers: $(STAMP)
	$(VENV)/bin/zswarm containers --cache .cache/containers --out results/containers

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/python tools/typecheck.py

bench: $(STAMP)
	$(VENV)/bin/zswarm bench law

# The docs' figures rendered from the result files in experiments/results/ (after a benchmark re-ran)
docs: $(STAMP)
	$(VENV)/bin/python -m zswarm.bench.doc_figures

clean:
	rm -rf $(VENV) build *.egg-info
