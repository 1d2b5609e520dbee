#!/bin/bash
# Install packages into a venv: with uv when it can be had from PyPI (a warm cache links the
# wheels in seconds, where pip unpacks them again: make setup 174 s -> ~35 s), else with pip.
# Same resolver inputs either way: pyproject.toml's pins, PyPI; the log is VENV/pip.log.
# Usage: tools/venv_install.sh VENV PIP-INSTALL-ARGS...
set -euo pipefail
venv=$1; shift
UV_VERSION=0.13.15
log=$venv/pip.log
if [ ! -x "$venv/bin/uv" ]; then
  "$venv/bin/python" -m pip install -q "uv==$UV_VERSION" >>"$log" 2>&1 || true
fi
if [ -x "$venv/bin/uv" ]; then
  # UV_NATIVE_TLS: the system's certificate store, as pip uses it here
  if UV_NATIVE_TLS=1 "$venv/bin/uv" pip install -q --python "$venv/bin/python" "$@" >>"$log" 2>&1; then
    exit 0
  fi
  echo "setup: uv could not install $* (see $log); trying pip" >&2
fi
"$venv/bin/python" -m pip install -q "$@" >>"$log" 2>&1 || { tail -30 "$log"; exit 1; }
