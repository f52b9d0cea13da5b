#!/bin/sh
# The report as a reader sees it (issue 14): the A.2 study's report, rendered by headless Chromium
# at 1280 px wide. Needs Debian's chromium (apt-get install -y --no-install-recommends chromium).
#     sh docs/screenshot.sh
set -e
out=$(mktemp -d)
flexbarrier report studies/a2_probabilistic/a2_study.toml --out "$out" --samples 200000
chromium --headless --no-sandbox --disable-gpu --disable-background-networking --disable-component-update \
    --no-first-run --disable-sync --user-data-dir="$out/chromium" --hide-scrollbars --window-size=1280,1400 \
    --screenshot=docs/img/report_1280.png "file://$out/report.html"
rm -rf "$out"
