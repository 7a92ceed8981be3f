#!/bin/sh
# Writes a throwaway PKI for the TLS tests into DIR (generated at test time, so that no private key
# is committed): ca.pem (test CA), server.pem/server.key (CN=localhost, SAN DNS:localhost and
# IP:127.0.0.1, signed by the CA), client.pem/client.key (a client certificate for mutual TLS,
# signed by the CA), other_ca.pem (an unrelated CA: verification against it must fail).
# Keys are EC P-256 (fast to generate), certificates valid for 2 days.
#   tests/data/tls/make_test_pki.sh DIR
set -eu
dir=$1
mkdir -p "$dir"
cd "$dir"
ec="-newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes"
openssl req -x509 $ec -keyout ca.key -out ca.pem -days 2 -subj /CN=sedmon-test-ca \
  -addext basicConstraints=critical,CA:TRUE -addext keyUsage=critical,keyCertSign,cRLSign 2>/dev/null
openssl req -x509 $ec -keyout other_ca.key -out other_ca.pem -days 2 -subj /CN=sedmon-other-ca \
  -addext basicConstraints=critical,CA:TRUE -addext keyUsage=critical,keyCertSign,cRLSign 2>/dev/null
for who in server client; do
  if [ "$who" = server ]; then
    printf 'subjectAltName=DNS:localhost,IP:127.0.0.1\nextendedKeyUsage=serverAuth\n' > $who.ext
    cn=localhost
  else
    printf 'extendedKeyUsage=clientAuth\n' > $who.ext
    cn=sedmon-test-robot
  fi
  openssl req $ec -keyout $who.key -out $who.csr -subj /CN=$cn 2>/dev/null
  openssl x509 -req -in $who.csr -CA ca.pem -CAkey ca.key -CAcreateserial -out $who.pem -days 2 \
    -extfile $who.ext 2>/dev/null
done
chmod 600 ./*.key
rm -f ./*.csr ./*.ext ./*.srl
