#!/bin/sh
# Empty sources for every target Cargo.toml and python/Cargo.toml declare, so that the
# Containerfile's builder can compile the dependencies in a layer of their own from the
# manifests and Cargo.lock alone (reused while only gyrofuse's sources change). Run in
# the folder holding the manifests; the bench targets are read from Cargo.toml, so a new
# bench cannot break the layer. .ci/image checks that cargo accepts the result.
set -eu
mkdir -p src python/src benches
echo 'fn main() {}' > src/main.rs
: > src/lib.rs
: > python/src/lib.rs
for b in $(grep -A1 '^\[\[bench\]\]' Cargo.toml | sed -n 's/^name = "\(.*\)"/\1/p'); do
    echo 'fn main() {}' > "benches/$b.rs"
done
