# Convenience wrappers around scripts/dev.py (which needs only Python 3.11+ and pip).
.PHONY: setup run test bench
setup:
	python3 scripts/dev.py setup
run:
	python3 scripts/dev.py run
test:
	python3 scripts/dev.py test
bench: setup
	.venv/bin/python scripts/bench.py
