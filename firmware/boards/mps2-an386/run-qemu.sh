#!/usr/bin/env bash
# Builds the mps2-an386 image (unless --elf is given) and boots it under QEMU with the
# host link (UART0) on a pty and the console (UART1) on stdout. Prints the pty path;
# with --link PATH also makes PATH a symlink to it. Ctrl-C (or killing this script)
# stops QEMU.
#
#   firmware/boards/mps2-an386/run-qemu.sh [--link PATH] [--elf ELF] [--no-icount]
#   threadcam info --port /dev/pts/N        # in another terminal
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../../.." && pwd)"
link="" elf="" icount=(-icount shift=0)
while [ $# -gt 0 ]; do
    case "$1" in
        --link) link="$2"; shift 2 ;;
        --elf) elf="$2"; shift 2 ;;
        --no-icount) icount=(); shift ;;
        -h|--help) sed -n '2,9p' "$0"; exit 0 ;;
        *) echo "unknown argument: $1" >&2; exit 2 ;;
    esac
done
command -v qemu-system-arm >/dev/null || { echo "qemu-system-arm not found (apt-get install qemu-system-arm)" >&2; exit 2; }
if [ -z "$elf" ]; then
    target_dir="${CARGO_TARGET_DIR:-$root/target}/mps2-an386"
    CARGO_TARGET_DIR="$target_dir" cargo build --release --quiet \
        --manifest-path "$here/Cargo.toml" --target thumbv7em-none-eabihf
    elf="$target_dir/thumbv7em-none-eabihf/release/threadcam-mps2-an386"
fi
pty_file="$(mktemp)"
# QEMU names the pty on stdout ("char device redirected to /dev/pts/N (label
# serial0)"), among the console lines: pass everything through, note the path.
qemu-system-arm -machine mps2-an386 -display none -monitor none "${icount[@]}" \
    -semihosting-config enable=on,target=native \
    -serial pty -serial stdio -kernel "$elf" </dev/null \
    > >(while IFS= read -r line; do
            case "$line" in
                *"char device redirected to /dev/pts/"*)
                    p="${line#*redirected to }"; echo "${p%% *}" > "$pty_file" ;;
            esac
            printf '%s\n' "$line"
        done) 2>&1 &
qemu=$!
trap 'kill "$qemu" 2>/dev/null || true; rm -f "$pty_file"; if [ -n "$link" ]; then rm -f "$link"; fi' EXIT
pty=""
for _ in $(seq 100); do
    pty="$(cat "$pty_file")"
    [ -n "$pty" ] && break
    kill -0 "$qemu" 2>/dev/null || exit 1
    sleep 0.1
done
[ -n "$pty" ] || { echo "QEMU did not report its pty" >&2; exit 1; }
if [ -n "$link" ]; then ln -sfn "$pty" "$link"; fi
echo "threadcam mps2-an386 under QEMU: host link on $pty${link:+ (and $link)}" >&2
wait "$qemu"
