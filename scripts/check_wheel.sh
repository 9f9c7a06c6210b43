#!/usr/bin/env bash
# Build ppm_pin's wheel, install it into a fresh virtual environment and run the main job's quick
# path there with no compiler on PATH (`ppm-pin info`, one `ppm-pin validate`): the proof that
# nothing is compiled at run time. Run from the repository root after the README's test command
# (it reuses .venv's build requirements and its CMake build folder, so only the wheel is packed).
set -euo pipefail
cd "$(dirname "$0")/.."
python=.venv/bin/python
workdir=$(mktemp -d)
trap 'rm -rf "$workdir"' EXIT
# the build requirements of pyproject.toml, in the build environment (.venv)
$python - > "$workdir/build-requires.txt" <<'PY'
import tomllib
print("\n".join(tomllib.load(open("pyproject.toml", "rb"))["build-system"]["requires"]))
PY
.venv/bin/pip install -q -r "$workdir/build-requires.txt"
rm -rf dist .venv-wheel
# its own build folder: the editable install's was configured in pip's isolated environment
.venv/bin/pip wheel -q --no-deps --no-build-isolation -C build-dir=build/wheel -w dist .
python3 -m venv .venv-wheel
.venv-wheel/bin/pip install -q dist/ppm_pin-*.whl
# PATH holds the wheel's environment only: no cc, c++, gcc, clang.
bare="$PWD/.venv-wheel/bin"
for compiler in cc c++ gcc g++ clang clang++; do
  if PATH="$bare" command -v "$compiler" >/dev/null 2>&1; then
    echo "check_wheel: $compiler is on the restricted PATH" >&2
    exit 1
  fi
done
(
  cd "$workdir"  # not the source tree: the installed wheel is what runs
  start=$(date +%s.%N)
  env -i PATH="$bare" HOME="$workdir" MPLBACKEND=Agg "$bare/ppm-pin" info > info.txt
  end=$(date +%s.%N)
  grep -q "reduced mass matrix" info.txt
  echo "check_wheel: ppm-pin info from the wheel with no compiler on PATH took $(echo "$end - $start" | bc) s"
  env -i PATH="$bare" HOME="$workdir" MPLBACKEND=Agg "$bare/ppm-pin" validate --model derived --n-states 200 > validate.txt
  echo "check_wheel: ppm-pin validate from the wheel: $(head -1 validate.txt)"
)
