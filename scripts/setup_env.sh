#!/usr/bin/env bash
# Create (or reuse) the project's virtual environment in .venv from requirements.txt.
# Re-installs only when the requirements changed since the last successful install.
# FIBERCLOTH_BPY=4.2.23 (any pinned bpy) builds the same environment with that bpy in
# place of requirements.txt's (the version matrix, scripts/version_matrix.py).
# The reference renderer (scripts/reference_renderer.py, tests and benchmarks only) runs
# Mitsuba 3 on LLVM 19: installed with apt-get where that is available and we are root.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
if ! ls /usr/lib/*/libLLVM-19*.so* >/dev/null 2>&1 && ! ls /usr/lib/llvm-19/lib/libLLVM*.so* >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "setup_env: installing libllvm19 (the reference renderer's LLVM)"
    apt-get install -y -qq libllvm19 >/dev/null || { apt-get update -qq && apt-get install -y -qq libllvm19 >/dev/null; }
  else
    echo "setup_env: LLVM 19 not found; the reference renderer's tests will fail until it is installed (Debian/Ubuntu: apt-get install libllvm19) or DRJIT_LIBLLVM_PATH names a libLLVM" >&2
  fi
fi
venv="${FIBERCLOTH_VENV:-$root/.venv}"
python="${PYTHON:-python3.11}"
command -v "$python" >/dev/null 2>&1 || python=python3
stamp="$venv/.fibercloth-requirements"
wanted="$(mktemp)"
trap 'rm -f "$wanted"' EXIT
if [ -n "${FIBERCLOTH_BPY:-}" ]; then
  sed "s/^bpy==.*/bpy==${FIBERCLOTH_BPY}/" "$root/requirements.txt" > "$wanted"
else
  cp "$root/requirements.txt" "$wanted"
fi
if [ -x "$venv/bin/python" ] && [ -f "$stamp" ] && cmp -s "$stamp" "$wanted"; then
  exit 0
fi
version="$("$python" -c 'import sys; print("%d.%d" % sys.version_info[:2])')"
if [ "$version" != "3.11" ]; then
  echo "setup_env: the bpy wheels need Python 3.11, found $python = $version" >&2
  exit 1
fi
start=$(date +%s)
echo "setup_env: creating $venv (bpy is ~800 MB, about a minute)"
"$python" -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$wanted"
cp "$wanted" "$stamp"
echo "setup_env: ready in $(( $(date +%s) - start )) s"
