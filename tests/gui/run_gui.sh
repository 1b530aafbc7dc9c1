#!/usr/bin/env bash
# The GUI test: a Blender with a window (by default Debian 13's Blender 4.3 under a virtual
# screen, ../shared/tools/real-blender --xvfb) installs the built zip, opens the sample scene and
# is driven by tests/gui/gui_session.py with simulated mouse events (--enable-event-simulate).
#
#   tests/gui/run_gui.sh            # after `make build`; `make test-gui` does both
#
# Environment: BLENDER (the command, default "../shared/tools/real-blender --xvfb"), GUI_TIMEOUT
# (seconds before Blender is killed, default 240), GUI_OUT (screenshots, default out/gui).
# HOME and BLENDER_USER_RESOURCES are a fresh folder under /tmp, removed afterwards. Prints
# each check, then `gui: N passed, M failed`; exits non-zero if a check failed, the session did
# not finish (exception, hang, crash) or no result was written.
set -u
cd "$(dirname "$0")/../.."
BLENDER=${BLENDER:-../shared/tools/real-blender --xvfb}
case " $BLENDER " in              # real-blender needs its virtual screen for a window
  *real-blender\ *) case " $BLENDER " in *" --xvfb "*) ;; *) BLENDER="${BLENDER/real-blender/real-blender --xvfb}" ;; esac ;;
esac
GUI_TIMEOUT=${GUI_TIMEOUT:-240}
GUI_OUT=${GUI_OUT:-out/gui}
zip=$(ls -t dist/eye_servo-*.zip 2>/dev/null | head -1)
if [ -z "$zip" ]; then echo "gui: no dist/eye_servo-*.zip: run make build first" >&2; echo "gui: 0 passed, 1 failed"; exit 2; fi

home=$(mktemp -d /tmp/eye-servo-gui.XXXXXX)
trap 'rm -rf "$home"' EXIT
export HOME=$home BLENDER_USER_RESOURCES=$home/blender
mkdir -p "$GUI_OUT"
rm -f "$GUI_OUT"/*.png "$GUI_OUT"/blender.log "$GUI_OUT"/result.json
out=$(cd "$GUI_OUT" && pwd)
started=$(date +%s)

# No splash screen over the window: preferences saved first, in the background, same user folder.
timeout 120 $BLENDER --background --python-exit-code 1 --python tests/gui/gui_session.py -- --prefs \
  >"$home/prefs.log" 2>&1 || { cat "$home/prefs.log"; echo "gui: saving preferences failed"; echo "gui: 0 passed, 1 failed"; exit 1; }

# timeout signals its whole process group: Blender and Xvfb inside the chroot end with it.
timeout -k 10 "$GUI_TIMEOUT" $BLENDER --enable-event-simulate --window-geometry 0 0 1600 900 \
  --python-exit-code 1 --python tests/gui/gui_session.py -- \
  --zip "$PWD/$zip" --out "$out" --result "$home/result.json" --timeout $(( GUI_TIMEOUT > 40 ? GUI_TIMEOUT - 20 : GUI_TIMEOUT / 2 )) \
  >"$out/blender.log" 2>&1
status=$?
grep '^gui: ' "$out/blender.log"
[ -f "$home/result.json" ] && cp "$home/result.json" "$out/result.json"
elapsed=$(( $(date +%s) - started ))

python3 - "$home/result.json" "$status" "$elapsed" "$out/blender.log" "$GUI_TIMEOUT" <<'PY'
import json, os, sys
path, status, elapsed, log, limit = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4], sys.argv[5]
problems, checks = [], []
killed = status in (124, 137)              # timeout's own status: Blender was killed
if killed:
    problems.append(f"Blender hung: killed after {limit} s (GUI_TIMEOUT); see {log}")
if os.path.exists(path):
    result = json.load(open(path))
    checks = result["checks"]
    for key, value in result.get("info", {}).items():
        print(f"gui: info {key}: {value}")
    if not killed and not result["finished"]:
        problems.append(f"the session did not finish: {result['error']} (Blender exit {status}); see {log}")
    elif not killed and status != 0:
        problems.append(f"Blender exited with {status}")
    if not checks:
        problems.append("no check ran")
elif not killed:
    problems.append(f"no result file (Blender exit {status}): see {log}")
passed = sum(c["ok"] for c in checks)
failed = sum(not c["ok"] for c in checks) + len(problems)
for problem in problems:
    print(f"gui: FAIL {problem}")
print(f"gui: took {elapsed} s (Blender exit {status}); screenshots in {os.path.dirname(log)}")
print(f"gui: {passed} passed, {failed} failed")
sys.exit(1 if failed else 0)
PY
