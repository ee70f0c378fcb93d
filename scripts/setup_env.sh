#!/usr/bin/env bash
# Create (or reuse) the project's virtual environment in .venv from requirements.txt.
# Re-installs only when requirements.txt changed since the last successful install.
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
if [ -x "$venv/bin/python" ] && [ -f "$stamp" ] && cmp -s "$stamp" "$root/requirements.txt"; then
  exit 0
fi
version="$("$python" -c 'import sys; print("%d.%d" % sys.version_info[:2])')"
if [ "$version" != "3.11" ]; then
  echo "setup_env: bpy 5.0.1 needs Python 3.11, found $python = $version" >&2
  exit 1
fi
start=$(date +%s)
echo "setup_env: creating $venv (bpy is ~800 MB, about a minute)"
"$python" -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$root/requirements.txt"
cp "$root/requirements.txt" "$stamp"
echo "setup_env: ready in $(( $(date +%s) - start )) s"
