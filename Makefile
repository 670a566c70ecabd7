# Every target creates .venv and installs tracdem into it when needed.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench bench-peers bench-threads reproduce check-cuda check-gpu clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/tracdem run scenarios/demo-cubes-slide-box.toml --out out/demo --overwrite
	$(BIN)/tracdem networks out/demo
	$(BIN)/tracdem stats out/demo
	$(BIN)/tracdem report out/demo
	$(BIN)/tracdem reproduce binary-stacks --quick --out out/demo --docs none
	@echo "demo: out/demo (results.h5, particles.pvd for ParaView, networks/, stats.csv, report.html); binary stacks: out/demo/binary-stacks, out/demo/reproduction.md, out/demo/claims.json"

reproduce: $(STAMP)
	$(BIN)/tracdem reproduce all --quick

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/run.py
	$(BIN)/python benchmarks/sorting.py
	$(BIN)/python benchmarks/overlap_bench.py
	$(BIN)/python benchmarks/cubes.py
	$(BIN)/python benchmarks/analysis_bench.py
	$(BIN)/python benchmarks/walls.py
	$(BIN)/python benchmarks/threads.py

bench-threads: $(STAMP)
	$(BIN)/python benchmarks/threads.py --peers

# the first GPU at hand: the kernel tests on cuda:0, run-to-run repeatability, the sphere benchmarks (8 minutes)
check-gpu: $(STAMP)
	$(BIN)/python benchmarks/check_gpu.py --budget 480

bench-peers: $(STAMP)
	$(BIN)/python benchmarks/run.py --peers
	$(BIN)/python benchmarks/cubes.py --peers
	$(BIN)/python benchmarks/threads.py --cubes 0 --peers

# every kernel module built for CUDA (sm_90) through Warp's NVRTC, no GPU needed (the polyhedron kernels take
# minutes); the test suite builds the light ones (tests/test_cuda_codegen.py)
check-cuda: $(STAMP)
	$(BIN)/python tests/cuda_codegen.py --all

clean:
	rm -rf $(VENV) out build src/*.egg-info
