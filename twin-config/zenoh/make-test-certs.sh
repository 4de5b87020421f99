#!/usr/bin/env bash
# A THROWAWAY certificate authority and certificates for a TEST fleet of hobtwin over Zenoh with
# mutual TLS (docs/security.md). Not for production: the keys are unencrypted, valid 30 days, and
# the passwords in users.txt are the fixed test ones the configs beside this script carry.
#
#   bash twin-config/zenoh/make-test-certs.sh [DIR] [HOB_ID ...]
#
# writes into DIR (default twin-config/zenoh/pki, ignored by git):
#   ca.pem, ca.key                 the test CA
#   router.pem, router.key         the router: subjectAltName IP:127.0.0.1, DNS:localhost
#   hob-<id>.pem/.key              one per hob (default: hob1 hob2), CN hob-<id>
#   twin-service.pem/.key          the twin service, CN twin-service
#   dashboard.pem/.key             a read-only dashboard, CN dashboard
#   recorder.pem/.key              a recorder of the hobs' inputs and the twins' outputs, CN recorder
#   intruder.pem/.key, intruder-ca.pem   a client certificate from ANOTHER CA (for the tests)
#   users.txt                      the router's user:password dictionary (the configs' test passwords)
# Certificates are X.509 v3 (rustls refuses v1), ECDSA P-256, keys PKCS#8 PEM.
set -euo pipefail
dir="${1:-twin-config/zenoh/pki}"
shift || true
hobs=("$@")
[ ${#hobs[@]} -gt 0 ] || hobs=(hob1 hob2)
days=30
mkdir -p "$dir"
cd "$dir"

key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2>/dev/null; }

ca() { # name  subject-CN
  key "$1.key"
  openssl req -x509 -new -key "$1.key" -sha256 -days "$days" -subj "/CN=$2" \
    -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" \
    -out "$1.pem"
}

leaf() { # CA-name  CN  extendedKeyUsage  [subjectAltName]
  key "$2.key"
  openssl req -new -key "$2.key" -subj "/CN=$2" -out "$2.csr"
  {
    echo "basicConstraints=critical,CA:FALSE"
    echo "keyUsage=critical,digitalSignature"
    echo "extendedKeyUsage=$3"
    [ -z "${4:-}" ] || echo "subjectAltName=$4"
  } > "$2.ext"
  openssl x509 -req -in "$2.csr" -CA "$1.pem" -CAkey "$1.key" -CAcreateserial -sha256 -days "$days" \
    -extfile "$2.ext" -out "$2.pem" 2>/dev/null
  rm -f "$2.csr" "$2.ext"
}

ca ca "hobtwin test CA (throwaway)"
leaf ca router serverAuth,clientAuth "IP:127.0.0.1,DNS:localhost"
for id in "${hobs[@]}"; do leaf ca "hob-$id" clientAuth; done
leaf ca twin-service clientAuth
leaf ca dashboard clientAuth
leaf ca recorder clientAuth
ca intruder-ca "another CA"
leaf intruder-ca intruder clientAuth
rm -f intruder-ca.key ./*.srl

{
  for id in "${hobs[@]}"; do echo "$id:$id-test-password"; done
  echo "twin-service:twin-service-test-password"
  echo "dashboard:dashboard-test-password"
  echo "recorder:recorder-test-password"
} > users.txt
chmod 600 ./*.key users.txt
for leaf in router twin-service dashboard recorder "${hobs[@]/#/hob-}"; do
  openssl verify -CAfile ca.pem "$leaf.pem" >/dev/null
done
echo "test certificates for ${hobs[*]}, twin-service, dashboard and recorder in $dir (throwaway, $days days)"
