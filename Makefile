# Convenience wrappers around scripts/dev.py (which needs only Python 3.11+ and pip).
.PHONY: setup run test bench mutants
setup:
	python3 scripts/dev.py setup
run:
	python3 scripts/dev.py run
test:
	python3 scripts/dev.py test
bench: setup
	.venv/bin/python scripts/bench.py
# Mutation testing (cosmic-ray, one worker, niced, on an exported copy of HEAD in /tmp/mutwork):
# not part of CI or of the tests; see docs/mutation.md.
mutants: setup
	nice -n 10 .venv/bin/python scripts/mutants.py
