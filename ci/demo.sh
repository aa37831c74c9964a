#!/usr/bin/env bash
# Quick start, first command: install, render the demo show as a draft (half
# size: hold stills, every fade frame, the captioned MP4, the contact sheet)
# and check it with the HTML report. Extra arguments go to `showrender render`.
SHOWRENDER_EXTRAS=test
source "$(dirname "$0")/env.sh"
out=renders/demo-draft   # a draft has its own folder; a full render goes to renders/demo
started=$SECONDS
showrender render cues/demo.yaml --scale 0.5 --out "$out" --resume "$@"
# The check's exit status says whether it found errors; the demo is meant to
# pass, but a failing check must not hide where the report is.
status=0
showrender check cues/demo.yaml --html "$out/check" --json "$out/check/report.json" || status=$?
cat <<MSG

Done in $((SECONDS - started)) s. Look at:
  the movie          $out/demo.mp4
  the contact sheet  $out/contact_sheet.png
  the check report   $out/check/index.html
  every frame        $out/frames/ and $out/holds/ (linear EXR; PNG previews of the holds)
Next:
  showrender render cues/demo.yaml                  # the full-size render, into renders/demo/
  showrender show cues cues/demo.yaml               # the cue list as it will play
  showrender still venues/demo venues/demo/looks/fog-gobo.json -o fog.exr --png fog.png
  bash ci/test.sh                                   # the test suite
MSG
exit "$status"
