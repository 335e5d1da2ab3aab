# The two commands a user needs: `make demo` and `make test`.
VENV := .venv
ACTIVATE := . $(VENV)/bin/activate

.PHONY: setup demo test bench clean

setup:
	@bash scripts/setup.sh

demo: setup
	@$(ACTIVATE) && demo

test: setup
	@$(ACTIVATE) && python -m pytest test

bench: setup
	@$(ACTIVATE) && python bench/run_all.py

clean:
	rm -rf build log $(VENV) outputs
