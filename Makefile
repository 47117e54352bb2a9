# sdpgen: `make demo` and `make test` each create .venv if missing and install
# the project into it; `make test` also installs the Debian tools its tests use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
EXAMPLES := $(wildcard examples/*.toml)
# Debian packages the tests need: compilers and checkers for the generated C,
# the Cortex-M cross toolchain and the emulator for the target run, CMake for
# the starter project and the CMake module, Frama-C (EVA) for the proofs.
DEBIAN_PACKAGES := gcc clang cppcheck gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm valgrind cmake frama-c-base
TOOLS := gcc clang cppcheck arm-none-eabi-gcc qemu-system-arm valgrind cmake frama-c
# The Python API reference (make docs): the public modules, into the build folder (not checked in).
DOCS_DIR := build/docs/api
DOCS_MODULES := sdpgen sdpgen.pytest_plugin

.PHONY: demo test test-fast generate firmware figures bench docs prove misra toolchains clean venv

venv: $(STAMP)

# The install prints nothing: setuptools' notice on every editable install with
# mapped package folders (templates/ -> sdpgen.templates) is silenced, nothing else.
$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	PYTHONWARNINGS="ignore:Editable installation" $(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

# The main job on the paper's example: show the solution, generate, verify.
demo: $(STAMP)
	$(BIN)/sdpgen show examples/paper_example.toml
	$(BIN)/sdpgen generate examples/paper_example.toml -o generated
	$(BIN)/sdpgen verify examples/paper_example.toml

# The whole suite on two workers (CI's machine has two cores); a test module stays on one
# worker, so a module's shared fixtures (one wheel and venv for the packaging tests) are built once.
test: $(STAMP) toolchains
	$(BIN)/python -m pytest -q -n 2 --dist loadfile

# The fast tier: no external tool, no slow test, on two workers (about 80 s).
test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 -m "not toolchain and not slow"

# Installs what is missing (as root, or through sudo); without either it says
# what is missing, and the tests that need it skip locally and fail in CI.
toolchains:
	@missing=""; for tool in $(TOOLS); do command -v $$tool >/dev/null 2>&1 || missing="$$missing $$tool"; done; \
	if [ -z "$$missing" ]; then exit 0; fi; \
	echo "missing:$$missing; installing $(DEBIAN_PACKAGES)"; \
	if [ "$$(id -u)" = 0 ]; then sudo=""; elif command -v sudo >/dev/null 2>&1; then sudo=sudo; else \
		echo "not root and no sudo: install $(DEBIAN_PACKAGES) yourself"; exit 0; fi; \
	$$sudo apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$sudo apt-get install -y -qq --no-install-recommends $(DEBIAN_PACKAGES)

generate: $(STAMP)
	for spec in $(EXAMPLES); do $(BIN)/sdpgen generate $$spec -o generated || exit $$?; done

# docs/figures/: the paper's Figs. 5 and 6, the linear-PIP claim, Monte Carlo, the examples.
figures: $(STAMP)
	$(BIN)/python examples/figures.py
	$(BIN)/python examples/cascaded_tanks/run.py

# Instructions per step (callgrind) against the online solve and a hand-written controller; on the
# Cortex-M cores (Unicorn, processor in the loop: bench/target.py); identification speed.
bench: $(STAMP) toolchains
	$(BIN)/python bench/run.py

# Cortex-M builds of the examples and their size report.
firmware: $(STAMP) toolchains
	$(BIN)/python examples/firmware/report.py --output docs/firmware.md

# The Python API reference from the docstrings (pdoc, numpydoc); any warning is an error.
docs: $(STAMP)
	rm -rf $(DOCS_DIR)
	$(BIN)/python -W error -m pdoc --docformat numpy --no-show-source -o $(DOCS_DIR) $(DOCS_MODULES)
	@echo "wrote $(DOCS_DIR)/index.html"

# Frama-C EVA proofs of every example (docs/proofs.md), then the MISRA C:2012 report (docs/misra.md).
prove: $(STAMP) toolchains
	$(BIN)/python examples/assurance/prove.py --output docs/proofs.md
	$(BIN)/python examples/assurance/misra.py --output docs/misra.md

# The MISRA C:2012 report of generated/ alone (cppcheck's misra addon).
misra: $(STAMP) toolchains
	$(BIN)/python examples/assurance/misra.py --output docs/misra.md

clean:
	rm -rf $(VENV) build dist *.egg-info .pytest_cache .hypothesis
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
