# Shared preamble of the examples' run.sh scripts (sourced, not run):
#   HERE    the example's folder
#   OUT     output folder (${OUT:-./out}, created)
#   QUICK   1 for the short form used by tests/test_examples.py
#   PYTHON  the Python that has fwctl installed (the one beside the fwctl script, else python3)
HERE="$(cd "$(dirname "${BASH_SOURCE[1]}")" && pwd)"
OUT="${OUT:-./out}"
QUICK="${QUICK:-0}"
PYTHON="${PYTHON:-$(dirname "$(command -v fwctl)")/python}"
[[ -x "$PYTHON" ]] || PYTHON=python3
mkdir -p "$OUT"
