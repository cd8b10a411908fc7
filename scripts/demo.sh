#!/usr/bin/env bash
# README command (a): install everything into .venv and run the main job on the built-in
# default, the simulated backhoe site (backhoe_swing, ~60 s) through the whole node graph.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup_env.sh runtime
exec .venv/bin/cw-safety demo "$@"
