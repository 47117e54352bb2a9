# sdpgen: `make demo` and `make test` each create .venv if missing and install
# the project into it.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
EXAMPLES := examples/paper_example.toml examples/paper_deadbeat.toml examples/paper_example_float.toml

.PHONY: demo test generate clean venv

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

# The main job on the paper's example: show the solution, generate, verify.
demo: $(STAMP)
	$(BIN)/sdpgen show examples/paper_example.toml
	$(BIN)/sdpgen generate examples/paper_example.toml -o generated
	$(BIN)/sdpgen verify examples/paper_example.toml

test: $(STAMP)
	$(BIN)/python -m pytest -q

generate: $(STAMP)
	for spec in $(EXAMPLES); do $(BIN)/sdpgen generate $$spec -o generated || exit $$?; done

clean:
	rm -rf $(VENV) build dist *.egg-info .pytest_cache .hypothesis
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
