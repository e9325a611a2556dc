# Two entry points: `make demo` and `make test`. Each builds its own virtual environment.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
OUT ?= paper_out

.PHONY: demo test audit lint format venv clean

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $@

venv: $(BIN)/.installed

demo: $(BIN)/.installed
	$(BIN)/fpik paper --out $(OUT)

lint: $(BIN)/.installed
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

test: lint
	$(BIN)/python -m pytest -q

# The compiled kernels index their workspace unchecked: the audit runs the tests that drive
# them with numba's bounds checks on (a cache of its own, so none of that code lands in the
# package's) and glibc's heap checks.
AUDIT_TESTS := tests/test_kernels_fields.py tests/test_kernels_narrow.py \
	tests/test_kernels_dense.py tests/test_kernels_jacobi.py tests/test_kernels_so3.py \
	tests/test_kernels_secant.py tests/test_kernels_solvers.py tests/test_kernels_turning.py \
	tests/test_kernels_commit.py tests/test_point.py

audit: $(BIN)/.installed
	@tmp=$$(mktemp -d) && trap 'rm -rf "$$tmp"' EXIT && \
	NUMBA_BOUNDSCHECK=1 NUMBA_CACHE_DIR="$$tmp/numba" MALLOC_CHECK_=3 \
	$(BIN)/python -m pytest -q -p no:cacheprovider --basetemp="$$tmp/pytest" $(AUDIT_TESTS)

format: $(BIN)/.installed
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache .ruff_cache .hypothesis
