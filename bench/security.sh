#!/usr/bin/env bash
# IEEE 1609.2 sign/verify rates of v2x-security next to OpenSSL's ECDSA
# P-256, measured in one run (same machine, same load):
#
#   cargo bench -p v2x-security --bench security   (3 s per operation)
#   openssl speed -seconds 3 ecdsap256             (3 s sign, 3 s verify)
#
# Prints operation, ours /s, OpenSSL /s, ratio (ours / OpenSSL). A verify
# whose signer certificate is not cached checks the certificate's chain
# too: two ECDSA verifications, so its OpenSSL column is OpenSSL's verify
# rate / 2. Both sides run on one core. Installs nothing: needs openssl
# (Debian base has it) and cargo. Usage: bench/security.sh
set -euo pipefail
cd "$(dirname "$0")/.."

command -v openssl >/dev/null || { echo "bench/security.sh: openssl not found" >&2; exit 1; }
logs=$(mktemp -d)
trap 'rm -rf "$logs"' EXIT

echo "load before: $(cut -d' ' -f1-3 /proc/loadavg)"
cargo bench -p v2x-security --bench security >"$logs/ours.txt" 2>"$logs/build.txt" || {
  tail -n 20 "$logs/build.txt" >&2
  exit 1
}
openssl speed -seconds 3 ecdsap256 >"$logs/openssl.txt" 2>/dev/null
echo "load after:  $(cut -d' ' -f1-3 /proc/loadavg)"
echo "openssl: $(openssl version)"

ours() { # the rate on the bench's line that starts with $1
  awk -v k="$1" 'index($0, k) == 1 { print $(NF - 1) }' "$logs/ours.txt"
}
sign=$(ours "sign (digest signer)")
hit=$(ours "verify, certificate cached")
miss=$(ours "verify, certificate not cached")
# "256 bits ecdsa (nistp256)   0.0000s   0.0001s  49761.1  15694.4"
read -r ossl_sign ossl_verify < <(awk '/ecdsa \(nistp256\)/ { print $(NF - 1), $NF }' "$logs/openssl.txt")
for v in sign hit miss ossl_sign ossl_verify; do
  [ -n "${!v}" ] || { echo "bench/security.sh: could not parse $v" >&2; cat "$logs/ours.txt" "$logs/openssl.txt" >&2; exit 1; }
done

awk -v s="$sign" -v h="$hit" -v m="$miss" -v os="$ossl_sign" -v ov="$ossl_verify" 'BEGIN {
  printf "| %-34s | %9s | %10s | %5s |\n", "operation", "ours /s", "OpenSSL /s", "ratio"
  printf "|%s|%s|%s|%s|\n", "------------------------------------", "----------:", "-----------:", "------:"
  printf "| %-34s | %9.0f | %10.0f | %5.2f |\n", "sign", s, os, s / os
  printf "| %-34s | %9.0f | %10.0f | %5.2f |\n", "verify, certificate cached", h, ov, h / ov
  printf "| %-34s | %9.0f | %10.0f | %5.2f |\n", "verify, certificate not cached", m, ov / 2, m / (ov / 2)
  printf "goals (issue 29): sign ratio >= 1.0 %s, cached verify >= 1.5 %s, not cached >= 0.8 %s\n", (s / os >= 1.0 ? "yes" : "no"), (h / ov >= 1.5 ? "yes" : "no"), (m / (ov / 2) >= 0.8 ? "yes" : "no")
}'
