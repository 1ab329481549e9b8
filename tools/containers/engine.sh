# Sourced by the container tools (tools/build-base-image, tools/container-image,
# tools/container-demo): picks the engine and, for podman, the bench's own configuration.
#   ECO_CONTAINER_ENGINE   podman | docker (default: podman if installed, else docker)
#   ECO_CACHE_DIR          where base rootfs, podman storage and guest images survive between
#                          runs, outside the clone (default /var/cache/eco-bench)
#   ECO_PODMAN_CONF        bench (default) | system: 'system' uses the machine's own podman
#                          configuration and storage instead of the bench's
# The bench's podman configuration is what this kind of machine needs (each setting's reason
# is in docs/CONTAINERS.md): vfs storage, the cgroupfs manager, runc, fixed ulimits, no
# registries. Its storage lives under the cache, apart from any other podman user's.
# shellcheck shell=bash

# shellcheck source=tools/eco_cache.sh
source "$(dirname "${BASH_SOURCE[0]}")/../eco_cache.sh"   # eco_cache_dir

# One line naming the make target, then a non-zero return; the callers exit with it.
eco_require() {  # eco_require COMMAND TARGET
  if ! command -v "$1" >/dev/null 2>&1; then
    echo "${ECO_TOOL:-$(basename "$0")}: $1 is not installed; run 'make $2' (as root) to install it" >&2
    return 3
  fi
}

eco_engine() {
  local engine=${ECO_CONTAINER_ENGINE:-}
  if [ -z "$engine" ]; then
    if command -v podman >/dev/null 2>&1; then engine=podman
    elif command -v docker >/dev/null 2>&1; then engine=docker
    else
      echo "${ECO_TOOL:-$(basename "$0")}: neither podman nor docker is installed; run 'make setup-containers' (as root) to install podman" >&2
      return 3
    fi
  fi
  eco_require "$engine" setup-containers || return
  printf '%s\n' "$engine"
}

# Exports CONTAINERS_STORAGE_CONF, CONTAINERS_CONF and CONTAINERS_REGISTRIES_CONF for podman.
eco_podman_config() {
  [ "${ECO_PODMAN_CONF:-bench}" = system ] && return 0
  local conf root
  root=$(eco_cache_dir)/podman
  conf=$root/conf
  mkdir -p "$conf" "$root/storage" "$root/run"
  cat >"$conf/storage.conf" <<CONF
[storage]
driver = "vfs"
graphroot = "$root/storage"
runroot = "$root/run"
CONF
  cat >"$conf/containers.conf" <<'CONF'
[containers]
default_ulimits = ["nofile=20000:20000", "nproc=32768:32768"]
[engine]
cgroup_manager = "cgroupfs"
events_logger = "file"
runtime = "runc"
CONF
  cat >"$conf/registries.conf" <<'CONF'
unqualified-search-registries = []
CONF
  export CONTAINERS_STORAGE_CONF=$conf/storage.conf CONTAINERS_CONF=$conf/containers.conf \
    CONTAINERS_REGISTRIES_CONF=$conf/registries.conf
}

# The Debian mirror this machine's apt uses (deb.debian.org when it names none).
eco_debian_mirror() {
  local uri
  uri=$(sed -n 's/^URIs: *//p' /etc/apt/sources.list.d/debian.sources 2>/dev/null | head -1)
  printf '%s\n' "${ECO_DEBIAN_MIRROR:-${uri:-http://deb.debian.org/debian}}"
}
