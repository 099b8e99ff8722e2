#!/usr/bin/env bash
# Build the documentation with every warning as an error (the gallery scripts run too).
# Usage: bash docs/build.sh [--clean]   (after: pip install ".[docs]")
#
# MathJax is served from the built site itself (docs/_build/html/_static/mathjax), so the
# pages show typeset math when opened from disk without a network. The pinned MathJax
# release is fetched once with `npm pack` from the npm registry into docs/.mathjax/ (not in
# git) and copied into the build. ROBUSTID_MATHJAX_DIR=/path/to/mathjax/es5 uses an
# existing copy instead. If no local MathJax can be had the build fails: it never falls
# back to a CDN.
set -euo pipefail
cd "$(dirname "$0")/.."

MATHJAX_VERSION=3.2.2
MATHJAX_SHA256=1b9c0a1c44df864e915690558e72adb9cc5203360daefd385084ced3b6c64c09
MATHJAX_CACHE=docs/.mathjax

die() {
    echo "docs/build.sh: error: $*" >&2
    exit 1
}

fetch_mathjax() {
    # Prints the path of a MathJax es5/ directory (the one with tex-chtml.js).
    if [[ -n "${ROBUSTID_MATHJAX_DIR:-}" ]]; then
        [[ -f "$ROBUSTID_MATHJAX_DIR/tex-chtml.js" ]] ||
            die "ROBUSTID_MATHJAX_DIR=$ROBUSTID_MATHJAX_DIR has no tex-chtml.js (want MathJax 3's es5/ directory)"
        echo "$ROBUSTID_MATHJAX_DIR"
        return
    fi
    local dest="$MATHJAX_CACHE/mathjax-$MATHJAX_VERSION"
    if [[ ! -f "$dest/es5/tex-chtml.js" ]]; then
        command -v npm >/dev/null ||
            die "npm not found: it is needed once to fetch MathJax $MATHJAX_VERSION for offline math (apt-get install -y npm, or set ROBUSTID_MATHJAX_DIR)"
        mkdir -p "$MATHJAX_CACHE"
        local tgz="$MATHJAX_CACHE/mathjax-$MATHJAX_VERSION.tgz"
        if [[ ! -f "$tgz" ]]; then
            echo "docs/build.sh: fetching MathJax $MATHJAX_VERSION (npm pack) into $MATHJAX_CACHE/" >&2
            (cd "$MATHJAX_CACHE" && npm pack --loglevel=error "mathjax@$MATHJAX_VERSION" >/dev/null) ||
                die "npm pack mathjax@$MATHJAX_VERSION failed: no local MathJax, and the docs do not fall back to a CDN (set ROBUSTID_MATHJAX_DIR to an existing MathJax 3 es5/ directory)"
        fi
        echo "$MATHJAX_SHA256  $tgz" | sha256sum --check --status ||
            { rm -f "$tgz"; die "$tgz does not have the pinned SHA-256 $MATHJAX_SHA256 (removed; run again)"; }
        rm -rf "$dest" "$dest.tmp"
        mkdir -p "$dest.tmp"
        tar -xzf "$tgz" -C "$dest.tmp" --strip-components=1 package/es5 package/LICENSE
        mv "$dest.tmp" "$dest"
    fi
    echo "$dest/es5"
}

if [[ "${1:-}" == "--clean" ]]; then
    rm -rf docs/_build docs/auto_examples docs/generated docs/sg_execution_times.rst
fi
mathjax_dir="$(fetch_mathjax)"

export MPLBACKEND=Agg
# the gallery runs the compiled kernels (compiled here if the cache has none), as the
# tests that check its figures do
export ROBUSTID_KERNELS=compiled
sphinx-build -W --keep-going -b html docs docs/_build/html

# conf.py's mathjax_path is "mathjax/tex-chtml.js", relative to _static/.
rm -rf docs/_build/html/_static/mathjax
cp -r "$mathjax_dir" docs/_build/html/_static/mathjax
if [[ -f "$mathjax_dir/../LICENSE" ]]; then
    cp "$mathjax_dir/../LICENSE" docs/_build/html/_static/mathjax/LICENSE
fi
[[ -f docs/_build/html/_static/mathjax/tex-chtml.js ]] || die "MathJax was not copied into the build"
echo "docs/build.sh: MathJax from $mathjax_dir copied to docs/_build/html/_static/mathjax"
