#!/usr/bin/env bash
# Refresh web/vendor/three/ from npm at the version pinned in web/package.json.
#
# Copies only the files listed under "vendored.three" in web/package.json (the builds and the addons the page
# imports, plus what those import) and writes web/vendor/three/MANIFEST.json with each file's sha256, which
# tests/web/test_vendor.py checks. Needs node and npm (the npm registry); touches nothing outside web/vendor/three.
set -euo pipefail

web_dir="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
version="$(node -p "require('$web_dir/package.json').dependencies.three")"
if [[ ! "$version" =~ ^[0-9]+\.[0-9]+\.[0-9]+$ ]]; then
  echo "vendor-three: web/package.json must pin an exact three version (got '$version')" >&2
  exit 2
fi

tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
(cd "$tmp" && npm pack --silent "three@$version" >/dev/null && tar xzf "three-$version.tgz")
pkg="$tmp/package"
packed_version="$(node -p "require('$pkg/package.json').version")"
if [[ "$packed_version" != "$version" ]]; then
  echo "vendor-three: npm gave three $packed_version, expected $version" >&2
  exit 1
fi

dest="$web_dir/vendor/three"
rm -rf "$dest"
mkdir -p "$dest"
files=()
while IFS= read -r rel; do files+=("$rel"); done < <(node -p "require('$web_dir/package.json').vendored.three.join('\n')")
for rel in "${files[@]}"; do
  if [[ ! -f "$pkg/$rel" ]]; then
    echo "vendor-three: three@$version has no file $rel (update vendored.three in web/package.json)" >&2
    exit 1
  fi
  mkdir -p "$dest/$(dirname "$rel")"
  cp "$pkg/$rel" "$dest/$rel"
done

# MANIFEST.json: version + sha256 of every vendored file, sorted by path.
node - "$dest" "$version" "${files[@]}" <<'JS'
const [dest, version, ...files] = process.argv.slice(2);
const fs = require('fs');
const crypto = require('crypto');
const sha256 = {};
for (const rel of [...files].sort()) {
  sha256[rel] = crypto.createHash('sha256').update(fs.readFileSync(`${dest}/${rel}`)).digest('hex');
}
const manifest = { package: 'three', version, source: `npm pack three@${version}`, sha256 };
fs.writeFileSync(`${dest}/MANIFEST.json`, JSON.stringify(manifest, null, 2) + '\n');
JS
echo "vendored three@$version: ${#files[@]} files in $dest"
