# The two commands of the README:
#   make book   build the HTML book (executes every notebook at LOCSAFE_BUDGET=paper)
#   make test   unit tests + every notebook at LOCSAFE_BUDGET=ci + book structure check
# Both create .venv from environment.lock when it is missing or older than the lock.

SHELL := /bin/bash
.SHELLFLAGS := -eo pipefail -c
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.locsafe-installed
# pip here warns about every package missing from the machine's local mirrors.
QUIET_PIP := grep -v '^WARNING: Location' || true

.PHONY: book test venv lock clean

venv: $(STAMP)

$(STAMP): environment.lock pyproject.toml
	@echo "== creating $(VENV) from environment.lock"
	@start=$$(date +%s); \
	rm -rf $(VENV); \
	$(PYTHON) -m venv $(VENV); \
	$(BIN)/pip install -q --disable-pip-version-check -r environment.lock 2>&1 | $(QUIET_PIP); \
	$(BIN)/pip install -q --disable-pip-version-check --no-deps --no-build-isolation -e . 2>&1 | $(QUIET_PIP); \
	$(BIN)/python -c "import locsafe_core, torch; assert not torch.version.cuda, 'a CUDA torch was installed'"; \
	touch $(STAMP); \
	echo "== environment ready in $$(( $$(date +%s) - start )) s ($$(du -sh $(VENV) | cut -f1))"

book: $(STAMP)
	@start=$$(date +%s); \
	rm -rf results/generated; \
	LOCSAFE_BUDGET=paper $(BIN)/sphinx-build -E -W --keep-going -b html -d book/_build/doctrees book book/_build/html; \
	echo "== book built in $$(( $$(date +%s) - start )) s: open book/_build/html/index.html"

test: $(STAMP)
	@LOCSAFE_BUDGET=ci $(BIN)/python -m pytest

# Regenerate environment.lock from pyproject.toml (needs the package index; uses uv).
# uv must see the CPU torch wheel's metadata: on this project's machines it lies
# in /opt/wheels; elsewhere point TORCH_CPU_SOURCE at PyTorch's CPU wheel index
# (e.g. TORCH_CPU_SOURCE="--extra-index-url <PyTorch CPU index URL>").
TORCH_CPU_SOURCE ?= --find-links /opt/wheels
lock:
	$(PYTHON) -m venv /tmp/locsafe-uv && /tmp/locsafe-uv/bin/pip install -q uv==0.13.8
	/tmp/locsafe-uv/bin/uv pip compile pyproject.toml --python-version 3.11 $(TORCH_CPU_SOURCE) \
	  --index-strategy unsafe-best-match --no-header --annotation-style line --quiet -o environment.lock

clean:
	rm -rf book/_build results/generated results/cache
