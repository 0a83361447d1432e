#!/usr/bin/env bash
# The Python package's wheels for three platforms, built on this Linux machine with tools from
# the registries: maturin and zig (the ziglang package, the cross linker) from PyPI for
# manylinux2014 x86_64 and aarch64, checked with auditwheel; Debian's mingw-w64 for Windows
# x86_64 (maturin's zig route is broken for windows-gnu, PyO3/maturin#922; PyO3 writes the
# python3.dll import library, feature generate-import-lib). One abi3 wheel (CPython >= 3.9) each.
# Run: the x86_64 wheel under the package's suite in a venv; the aarch64 wheel under the same
# suite in Debian's arm64 CPython on qemu-user (the packages fetched with apt-get download);
# the Windows wheel is built and inspected (its exports and the DLLs it needs), not run.
#   bash scripts/build-wheels.sh [OUT_DIR]   (default: target/wheels; needs root for apt-get)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-target/wheels}
work=$PWD/target/wheel-work
tools=$work/tools
mkdir -p "$work"
if [ ! -x "$tools/bin/python" ]; then python3 -m venv "$tools"; fi
"$tools/bin/pip" install --quiet --disable-pip-version-check "maturin>=1.5,<2" "ziglang<0.14" \
  "auditwheel>=6"
rustup target add aarch64-unknown-linux-gnu x86_64-pc-windows-gnu >/dev/null
apt_install() {
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q "$@" >/dev/null ||
    { apt-get update -q >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -q "$@" >/dev/null; }
}
command -v x86_64-w64-mingw32-gcc >/dev/null || apt_install gcc-mingw-w64-x86-64
command -v qemu-aarch64 >/dev/null || apt_install qemu-user
export PATH="$tools/bin:$PATH"
rm -rf "$out"
manifest=crates/tsloc-py/Cargo.toml
for target in x86_64-unknown-linux-gnu aarch64-unknown-linux-gnu; do
  maturin build --quiet --release --zig --target "$target" --compatibility manylinux2014 \
    --manifest-path "$manifest" --out "$out"
done
CARGO_TARGET_X86_64_PC_WINDOWS_GNU_LINKER=x86_64-w64-mingw32-gcc \
  maturin build --quiet --release --target x86_64-pc-windows-gnu --manifest-path "$manifest" \
  --out "$out"
ls -l "$out"
for wheel in "$out"/*manylinux*.whl; do
  # Fails when the wheel needs more than its manylinux tag allows.
  auditwheel show "$wheel"
done
# The Windows extension: PyInit__native exported, nothing needed beyond Windows' own DLLs and
# the stable ABI's python3.dll (no MinGW runtime DLL).
rm -rf "$work/win" && mkdir -p "$work/win"
python3 -c 'import sys, zipfile; zipfile.ZipFile(sys.argv[1]).extractall(sys.argv[2])' \
  "$out"/*win_amd64.whl "$work/win"
dump=$(x86_64-w64-mingw32-objdump -p "$work/win/tsloc/_native.pyd")
grep -q 'PyInit__native' <<<"$dump"
dlls=$(grep 'DLL Name' <<<"$dump" | awk '{print tolower($3)}' | sort -u | tr '\n' ' ')
echo "win_amd64: exports PyInit__native, needs $dlls"
for dll in $dlls; do
  case $dll in
    kernel32.dll | ntdll.dll | msvcrt.dll | python3.dll | bcryptprimitives.dll | api-ms-win-*.dll | ws2_32.dll | advapi32.dll | userenv.dll) ;;
    *) echo "win_amd64: $dll is not a Windows system DLL" >&2; exit 1 ;;
  esac
done
cargo build --quiet -p tsloc-cli
bin=$PWD/target/debug/tsloc
# x86_64, as a Linux user installs it.
venv=$work/x86_64
rm -rf "$venv" && python3 -m venv "$venv"
"$venv/bin/pip" install --quiet --disable-pip-version-check "pytest>=7" "numpy<2" \
  "$out"/*manylinux*x86_64.whl
echo "x86_64 wheel:"
TSLOC_BIN=$bin "$venv/bin/python" -m pytest -q -p no:cacheprovider crates/tsloc-py/tests
# aarch64: Debian's arm64 CPython on qemu-user, the wheel, numpy and pytest installed for it by
# the host's pip.
arm=$work/arm64
if [ ! -x "$arm/root/usr/bin/python3.11" ]; then
  dpkg --print-foreign-architectures | grep -q arm64 || dpkg --add-architecture arm64
  apt-get update -q >/dev/null
  rm -rf "$arm" && mkdir -p "$arm/debs"
  (cd "$arm/debs" && apt-get download -q python3.11-minimal:arm64 libpython3.11-minimal:arm64 \
    libpython3.11-stdlib:arm64 libc6:arm64 zlib1g:arm64 libexpat1:arm64 libssl3:arm64 \
    libffi8:arm64 libgcc-s1:arm64 libbz2-1.0:arm64 liblzma5:arm64 libsqlite3-0:arm64 \
    libuuid1:arm64 libtinfo6:arm64 libncursesw6:arm64 libreadline8:arm64 libdb5.3:arm64 \
    libnsl2:arm64 libtirpc3:arm64 libcrypt1:arm64 libstdc++6:arm64 >/dev/null 2>&1)
  for deb in "$arm"/debs/*.deb; do dpkg-deb -x "$deb" "$arm/root"; done
fi
rm -rf "$arm/site"
"$tools/bin/pip" install --quiet --disable-pip-version-check --target "$arm/site" \
  --platform manylinux2014_aarch64 --python-version 3.11 --implementation cp \
  --only-binary=:all: "$out"/*manylinux*aarch64.whl "numpy<2" "pytest>=7"
echo "aarch64 wheel ($(qemu-aarch64 -L "$arm/root" "$arm/root/usr/bin/python3.11" -c \
  'import platform, sys; print(platform.machine(), sys.version.split()[0])')):"
PYTHONPATH=$arm/site TSLOC_BIN=$bin qemu-aarch64 -L "$arm/root" \
  "$arm/root/usr/bin/python3.11" -m pytest -q -p no:cacheprovider crates/tsloc-py/tests
