# Sourced by the firmware examples' run scripts: installs what building and emulating a
# thumbv7em-none-eabihf firmware needs when it is missing — the target (rustup) and QEMU
# (Debian's qemu-system-arm) — and sets `target`.
target=thumbv7em-none-eabihf
if ! rustup target list --installed | grep -qx "$target"; then
  rustup target add "$target" >&2
fi
if ! command -v qemu-system-arm >/dev/null 2>&1; then
  if [ "$(id -u)" -eq 0 ]; then apt_get=(apt-get); else apt_get=(sudo apt-get); fi
  "${apt_get[@]}" install -y --no-install-recommends qemu-system-arm >&2 \
    || { "${apt_get[@]}" update >&2 && "${apt_get[@]}" install -y --no-install-recommends qemu-system-arm >&2; }
fi
