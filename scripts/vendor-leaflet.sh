#!/usr/bin/env bash
# Re-vendor Leaflet (the live page's map library) from the npm registry into the package:
# gcs_swarm/web/static/vendor/leaflet/ gets leaflet.js, leaflet.css, images/ and LICENSE of
# the given version (default the one vendored now). The page loads only these files: no CDN.
#   scripts/vendor-leaflet.sh [VERSION]
set -euo pipefail
cd "$(dirname "$0")/.."
version="${1:-1.9.4}"
dest=gcs_swarm/web/static/vendor/leaflet
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# npm pack checks the tarball against the registry's integrity hash
(cd "$tmp" && npm pack --silent "leaflet@${version}" >/dev/null && tar xzf leaflet-*.tgz)
rm -rf "$dest"
mkdir -p "$dest/images"
cp "$tmp/package/dist/leaflet.js" "$tmp/package/dist/leaflet.css" "$tmp/package/LICENSE" "$dest/"
cp "$tmp/package/dist/images/"*.png "$dest/images/"
# no source map is vendored: drop the comment that would make devtools ask for one
sed -i '/^\/\/# sourceMappingURL=/d' "$dest/leaflet.js"
echo "$version" > "$dest/VERSION"
echo "vendored leaflet $version into $dest"
