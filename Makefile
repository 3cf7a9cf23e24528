# Two commands set everything up on a fresh machine: `make render` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: render test references spreads mutants fuzz bench bench-batch quality clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip "setuptools>=68" wheel
	$(BIN)/python -m pip install -q -e '.[test]'
	touch $(STAMP)

render: $(STAMP)
	mkdir -p out
	$(BIN)/ssao render nave -o out/default.png
	@echo "wrote out/default.png"

test: $(STAMP)
	$(BIN)/python -m pytest -q

references: $(STAMP)
	$(BIN)/python -m pytest -q -p no:randomly tests/test_regression.py --regenerate-references
	cd examples/regression_project && ../../$(BIN)/python -m pytest -q -p no:randomly --ssao-regenerate

# How far honest renderers differ from the references, per case (reference_images/spread.json,
# its table in reference_images/README.md): llvmpipe variants, OSMesa, and Debian backports'
# Mesa and zink where apt-get can fetch them. Run after `make references`; ~10 min, niced.
spreads: $(STAMP)
	$(BIN)/python tests/spreads.py

# The mutation score (tests/mutants.py, catalogue in tests/mutant_catalogue.py): GLSL and
# settings-to-uniforms mutants against the regression suite at 256 bits (exact mode) and 128
# bits (tolerance mode), Python mutants against make test's files; tables into
# reference_images/README.md and tests/README.md. Not part of make test: about 2.5 hours, niced.
mutants: $(STAMP)
	$(BIN)/python tests/mutants.py check
	$(BIN)/python tests/mutants.py glsl
	$(BIN)/python tests/mutants.py glsl --width 128
	$(BIN)/python tests/mutants.py python --splice

fuzz: $(STAMP)
	SSAO_FUZZ_EXAMPLES=5000 $(BIN)/python -m pytest -q tests/test_fuzz.py

# QUALITY.md's tables and plot on the evaluation set (the real models are fetched once; the
# truths are cached in ~/.cache/ssao/references, so a rerun only renders). EEVEE's rows come
# from docs/quality/eevee.json (docs/quality/eevee_ao.py makes it; it needs Blender's bpy).
QUALITY_CMD = $(BIN)/ssao compare --eval-set --size 640x480 --spp 1024 --repeats 3 \
	--candidates docs/quality/candidates.toml --peer docs/quality/eevee.json -o out/quality --splice QUALITY.md --quiet

quality: $(STAMP)
	$(QUALITY_CMD) > /dev/null
	cp out/quality/pareto.png docs/images/quality_pareto.png
	cp out/quality/views.png docs/images/quality_views.png
	@echo "QUALITY.md tables, docs/images/quality_pareto.png and quality_views.png regenerated"

bench: $(STAMP)
	$(BIN)/ssao bench --json out/bench.json --plot out/bench.png

bench-batch: $(STAMP)
	mkdir -p out
	$(BIN)/python examples/bench_batch.py --json out/bench_batch.json

clean:
	rm -rf out build *.egg-info tests/_diffs
