# shellcheck shell=bash
# Sourced: where the bench keeps what survives between runs outside the clone (the base
# rootfs, podman's storage, the vcan guest): ECO_CACHE_DIR, default /var/cache/eco-bench.
# The one default; the container tools, the vcan tools and the Makefile read it here.
eco_cache_dir() {
  printf '%s\n' "${ECO_CACHE_DIR:-/var/cache/eco-bench}"
}
