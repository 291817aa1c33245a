#!/usr/bin/env bash
# Installs lavapipe (mesa-vulkan-drivers) from Debian 12's bookworm-backports when the machine is
# Debian 12 and its Mesa is older than 25; on other systems it leaves lavapipe as installed.
# Exits non-zero, with the installed Mesa left in place, where the archive can't be reached.
set -euo pipefail
. /etc/os-release
[ "${VERSION_CODENAME:-}" = bookworm ] || { echo "not Debian 12: lavapipe as installed" >&2; exit 0; }
installed=$(dpkg-query -W -f='${Version}' mesa-vulkan-drivers 2>/dev/null || echo 0)
if dpkg --compare-versions "$installed" ge 25; then
  exit 0
fi
list=/etc/apt/sources.list.d/bookworm-backports.sources
if ! grep -rqs 'bookworm-backports' /etc/apt/sources.list /etc/apt/sources.list.d/; then
  cat > "$list" <<'SOURCES'
Types: deb
URIs: http://deb.debian.org/debian
Suites: bookworm-backports
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
SOURCES
fi
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends -t bookworm-backports mesa-vulkan-drivers >/dev/null
echo "lavapipe: $(dpkg-query -W -f='mesa ${Version}' mesa-vulkan-drivers)" >&2
