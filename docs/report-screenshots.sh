#!/usr/bin/env bash
# Screenshots of a `tagan validate --report DIR` page for the README, taken
# with headless Chromium (Debian's `chromium` package; no Node, no driver).
#
# usage: docs/report-screenshots.sh [REPORT_DIR] [OUT_DIR] [SECTION_ID]
#   REPORT_DIR  folder holding index.html      (default: <repo>/target/tagan-demo/report)
#   OUT_DIR     where the PNGs go               (default: <repo>/docs/images)
#   SECTION_ID  id of one camera's section      (default: left_pad)
# Writes OUT_DIR/report_first_screen.png (top of the page, 1280x900) and
# OUT_DIR/report_camera.png (the section SECTION_ID at the top, 1280x1400).
# Arguments given are taken relative to the current directory; the defaults
# relative to the repository. Set CHROMIUM=/path/to/chromium to pick a binary.
#
# Why a wrapper page for the section: in Chromium's headless `--screenshot`
# mode, a scrolled top-level page (by `index.html#id`, or by a script calling
# scrollIntoView) comes out as a blank white PNG (seen with Chromium 156).
# A fragment inside an iframe scrolls and paints fine, so the section shot
# loads `index.html#SECTION_ID` in a full-window iframe of a throw-away page.
set -euo pipefail

die() {
    echo "report-screenshots: $*" >&2
    exit 1
}

script_dir="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo_dir="$(cd "$script_dir/.." && pwd)"

report_dir="${1:-$repo_dir/target/tagan-demo/report}"
out_dir="${2:-$repo_dir/docs/images}"
section="${3:-left_pad}"

chromium="${CHROMIUM:-$(command -v chromium || true)}"
[[ -n "$chromium" && -x "$chromium" ]] ||
    die "chromium not found (install with: apt-get install chromium)"

[[ -f "$report_dir/index.html" ]] || die "no index.html in report folder '$report_dir'"
report_dir="$(cd "$report_dir" && pwd)"
[[ "$section" =~ ^[A-Za-z0-9._~-]+$ ]] ||
    die "section id '$section' has characters this script does not put in a URL"
grep -q "id=\"$section\"" "$report_dir/index.html" ||
    die "no element with id=\"$section\" in $report_dir/index.html"
mkdir -p "$out_dir"
out_dir="$(cd "$out_dir" && pwd)"

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

# Percent-encodes a path for a file:// URL (keeps unreserved chars and '/').
url_path() {
    local s="$1" out="" c i
    local LC_ALL=C
    for ((i = 0; i < ${#s}; i++)); do
        c="${s:i:1}"
        case "$c" in
        [A-Za-z0-9/._~-]) out+="$c" ;;
        *) out+="$(printf '%%%02X' "'$c")" ;;
        esac
    done
    printf '%s' "$out"
}

# Checks that FILE is a PNG of WIDTH x HEIGHT pixels (reads the IHDR chunk).
check_png() {
    local file="$1" width="$2" height="$3" sig dims
    sig="$(od -An -tx1 -N8 "$file" | tr -d ' \n')"
    [[ "$sig" == "89504e470d0a1a0a" ]] || die "$file is not a PNG"
    dims="$(od -An -tu1 -j16 -N8 "$file" | awk '{print $1*16777216+$2*65536+$3*256+$4 "x" $5*16777216+$6*65536+$7*256+$8}')"
    [[ "$dims" == "${width}x${height}" ]] || die "$file is $dims, expected ${width}x${height}"
}

# shot NAME WIDTH HEIGHT URL: screenshot URL into OUT_DIR/NAME, atomically.
shot() {
    local name="$1" width="$2" height="$3" url="$4"
    local tmp="$work/$name" profile="$work/profile-$name" log="$work/$name.log"
    mkdir -p "$profile"
    if ! timeout 120 "$chromium" --headless --no-sandbox --disable-gpu \
        --hide-scrollbars --force-device-scale-factor=1 \
        --user-data-dir="$profile" --window-size="$width,$height" \
        --screenshot="$tmp" "$url" >"$log" 2>&1 || [[ ! -s "$tmp" ]]; then
        cat "$log" >&2
        die "chromium failed to screenshot $url"
    fi
    check_png "$tmp" "$width" "$height"
    mv -f "$tmp" "$out_dir/$name"
    echo "wrote $out_dir/$name (${width}x${height})"
}

index_url="file://$(url_path "$report_dir/index.html")"
shot report_first_screen.png 1280 900 "$index_url"

wrapper="$work/section.html"
cat >"$wrapper" <<EOF
<!doctype html>
<html><head><meta charset="utf-8"><title>$section</title></head>
<body style="margin:0;overflow:hidden">
<iframe src="$index_url#$section" style="display:block;border:0;width:100vw;height:100vh"></iframe>
</body></html>
EOF
shot report_camera.png 1280 1400 "file://$(url_path "$wrapper")"
