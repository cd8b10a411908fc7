#!/usr/bin/env bash
# Create .venv at the project root and install the pinned environment (idempotent).
#   scripts/setup_env.sh [runtime|test]
# Needs Python 3.11 (python3.11 or python3 of that version); installs Debian's dbus (private
# dbus-daemon for the fake BlueZ of the simulated site) and, for the tests, chromium (display
# tests) when they are missing.
set -euo pipefail
cd "$(dirname "$0")/.."
kind="${1:-runtime}"

apt_pkgs=()
# dbus-daemon: the simulated site's private bus for the fake BlueZ (demo and tests).
command -v dbus-daemon >/dev/null || apt_pkgs+=(dbus)
if [ "$kind" = test ]; then
  command -v chromium >/dev/null || apt_pkgs+=(chromium)
fi
if [ "${#apt_pkgs[@]}" -gt 0 ]; then
  sudo=''; [ "$(id -u)" -eq 0 ] || sudo='sudo'
  echo "installing Debian packages: ${apt_pkgs[*]}"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends \
    "${apt_pkgs[@]}" >/dev/null
fi

py="$(command -v python3.11 || command -v python3)"
"$py" -c 'import sys; assert sys.version_info[:2] == (3, 11), sys.version' \
  || { echo "Python 3.11 is required (found $("$py" --version))" >&2; exit 1; }
[ -x .venv/bin/python ] || "$py" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
req=requirements.txt; [ "$kind" = test ] && req=requirements-test.txt
.venv/bin/python -m pip install -q -c constraints.txt -r "$req"
.venv/bin/python -m pip install -q --no-deps -e .
.venv/bin/python -c 'import rclpy, sensor_msgs.msg, kiss_icp, rosbags, bleak' \
  || { echo 'environment check failed: rclpy or a dependency does not import' >&2; exit 1; }
