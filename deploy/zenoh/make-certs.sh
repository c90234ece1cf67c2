#!/usr/bin/env bash
# Make a test CA and one certificate per role for the secure profile.
# Usage: deploy/zenoh/make-certs.sh [DIR] [ROLE ...]   (default: ./certs, the usual roles)
# For a real lab, issue the certificates from the lab's own CA instead.
set -euo pipefail
dir=${1:-certs}; shift || true
roles=("$@"); [ ${#roles[@]} -gt 0 ] || roles=(router controller api gateway mocap record sim viewer)
mkdir -p "$dir"; cd "$dir"
openssl req -x509 -newkey rsa:2048 -nodes -days 365 -subj "/CN=wingman-ca" \
  -keyout ca-key.pem -out ca.pem 2>/dev/null
for role in "${roles[@]}"; do
  openssl req -newkey rsa:2048 -nodes -subj "/CN=$role" -keyout "$role-key.pem" -out "$role.csr" 2>/dev/null
  printf 'subjectAltName=DNS:localhost,IP:127.0.0.1\n' > "$role.ext"
  openssl x509 -req -in "$role.csr" -CA ca.pem -CAkey ca-key.pem -CAcreateserial -days 365 \
    -extfile "$role.ext" -out "$role.pem" 2>/dev/null
  rm -f "$role.csr" "$role.ext"
done
echo "certificates for ${roles[*]} in $(pwd)"
