# scripts/lib.sh -- sourced by scripts/setup, scripts/sanitize, scripts/fuzz and scripts/mcu-test: what they
# share. Expects the caller's say().

# apt_install PKG...: installs those of PKG that dpkg does not have (idempotent); sudo unless
# root. The lock timeout: another set-up step may be installing packages at the same moment.
apt_install() {
  local p missing=() sudo=""
  for p in "$@"; do dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p"); done
  [ ${#missing[@]} -gt 0 ] || return 0
  [ "$(id -u)" -ne 0 ] && sudo="sudo"
  say "installing apt packages: ${missing[*]}"
  $sudo apt-get update -q >/dev/null
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -q -o DPkg::Lock::Timeout=600 \
    --no-install-recommends "${missing[@]}" >/dev/null
}

# build_errors LOG: the failing steps of a build log.
build_errors() {
  grep -E -A3 'FAILED|error' "$1" | head -n 60
}
