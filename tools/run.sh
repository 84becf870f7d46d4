#!/usr/bin/env bash
# Run a command inside the built SPEER environment (system ROS or venv, plus the colcon install).
set -eo pipefail
source "$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/env.sh"
exec "$@"
