#!/usr/bin/env bash
# Screenshots of README.md's first screen and of one guide chapter as a
# reader sees them rendered: pandoc (GitHub-flavoured Markdown to one
# self-contained HTML page, pictures inlined) and headless Chromium
# (Debian's `chromium` and `pandoc` packages).
#
# usage: docs/guide-screenshots.sh [CHAPTER] [OUT_DIR]
#   CHAPTER  a guide page relative to the repository (default docs/guide/calibrating.md)
#   OUT_DIR  where the PNGs go                        (default <repo>/docs/images)
# Writes OUT_DIR/readme_first_screen.png and OUT_DIR/guide_<chapter>.png
# (1280x900 each: what a reader sees before scrolling).
set -euo pipefail

die() {
    echo "guide-screenshots: $*" >&2
    exit 1
}

repo_dir="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
chapter="${1:-docs/guide/calibrating.md}"
out_dir="${2:-$repo_dir/docs/images}"
chromium="${CHROMIUM:-$(command -v chromium || true)}"
[[ -n "$chromium" && -x "$chromium" ]] || die "chromium not found (apt-get install chromium)"
command -v pandoc >/dev/null || die "pandoc not found (apt-get install pandoc)"
[[ -f "$repo_dir/$chapter" ]] || die "no page '$chapter' in $repo_dir"
mkdir -p "$out_dir"
out_dir="$(cd "$out_dir" && pwd)"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

css="$work/page.css"
cat > "$css" <<'CSS'
body{max-width:980px;margin:24px auto;padding:0 32px;font:16px/1.5 -apple-system,"Segoe UI",Helvetica,Arial,sans-serif;color:#1f2328}
h1,h2{border-bottom:1px solid #d1d9e0;padding-bottom:.3em}code{background:#eff1f3;padding:.2em .4em;border-radius:6px;font-size:85%}
pre{background:#f6f8fa;padding:16px;border-radius:6px;overflow:auto}pre code{background:none;padding:0}
table{border-collapse:collapse}td,th{border:1px solid #d1d9e0;padding:6px 13px}img{max-width:100%}
CSS

# One page: rendered from the page's own folder, so its relative pictures resolve.
shoot() {
    local page="$1" png="$2"
    local dir
    dir="$(dirname "$repo_dir/$page")"
    (cd "$dir" && pandoc --from gfm --to html5 --standalone --self-contained \
        --metadata pagetitle="$(basename "$page")" --css "$css" "$(basename "$page")" \
        -o "$work/page.html" 2>/dev/null) || die "pandoc failed on $page"
    "$chromium" --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
        --disable-background-networking --disable-component-update --disable-sync \
        --user-data-dir="$work/profile" --hide-scrollbars --window-size=1280,900 \
        --screenshot="$png" "file://$work/page.html" >/dev/null 2>&1 ||
        die "chromium failed on $page"
    [[ -s "$png" ]] || die "no screenshot of $page"
    echo "wrote $png"
}

shoot README.md "$out_dir/readme_first_screen.png"
name="$(basename "$chapter" .md)"
shoot "$chapter" "$out_dir/guide_${name}.png"
