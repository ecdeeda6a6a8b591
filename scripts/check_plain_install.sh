#!/usr/bin/env bash
# Prove that `pip install .` alone (no extras, not editable) gives a working product: a fresh venv outside the
# checkout, every module of core/ and app/ imports, and `vgnav serve` (no arguments: the shipped sample) answers
# 200 on both printed URLs within 60 s. Run by .ci/run; usage: bash scripts/check_plain_install.sh [VENV_DIR]
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
work="$(mktemp -d)"
venv="${1:-$work/venv}"
trap 'kill "${server_pid:-0}" 2>/dev/null || true; rm -rf "$work"' EXIT

python=${PYTHON:-python3}
"$python" -m venv "$venv"
"$venv/bin/python" -m pip install -q --upgrade pip
"$venv/bin/python" -m pip install -q "$repo"   # the project alone: no extras, no torch installed first

cd "$work"   # away from the checkout: imports must come from the installed package
"$venv/bin/python" - <<'EOF'
import importlib, pkgutil, sys
import app, core
names = [m.name for pkg in (core, app) for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + ".")]
failed = []
for name in names:
    try:
        importlib.import_module(name)
    except Exception as exc:   # report every module that fails, not only the first
        failed.append(f"{name}: {type(exc).__name__}: {exc}")
print(f"plain install: {len(names)} modules of core/ and app/ imported from {core.__path__[0]}, {len(failed)} failed")
# Imports inside functions (plotly for the Tune tab's plot, ...) run only when used: every third-party module any
# of them names must be installed too, except the optional extras', which say how to install them.
import ast, importlib.util, pathlib
EXTRAS = {"ray", "collada"}     # [ray], [collada]
lazy = set()
for pkg in (core, app):
    for path in pathlib.Path(pkg.__path__[0]).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                lazy |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                lazy.add(node.module.split(".")[0])
missing = sorted(name for name in lazy - EXTRAS - set(sys.stdlib_module_names) if importlib.util.find_spec(name) is None)
print(f"plain install: {len(lazy)} top-level modules named by imports, {len(missing)} not installed {missing}")
if missing:
    failed.append(f"imported somewhere but not installed: {', '.join(missing)}")
if failed:
    print("\n".join(failed), file=sys.stderr)
    sys.exit(1)
EOF

log="$work/serve.log"
"$venv/bin/vgnav" serve --state-dir "$work/state" --port 18480 >"$log" 2>&1 &
server_pid=$!
started=$SECONDS
deadline=$((SECONDS + 60))
urls=""
while ((SECONDS < deadline)); do
  urls="$(grep -o -e 'Workbench: http[^ ]*' -e 'REST API: http[^ ]*' "$log" | sed 's/.*: //' || true)"
  [ "$(echo "$urls" | grep -c .)" -ge 2 ] && break
  kill -0 "$server_pid" 2>/dev/null || { cat "$log"; echo "plain install: vgnav serve exited" >&2; exit 1; }
  sleep 1
done
[ "$(echo "$urls" | grep -c .)" -ge 2 ] || { cat "$log"; echo "plain install: no URLs within 60 s" >&2; exit 1; }
grep -q "source: sample" "$log" || { cat "$log"; echo "plain install: not serving the shipped sample" >&2; exit 1; }
for url in $urls; do
  code=""
  while ((SECONDS < deadline)); do
    # 200 and an HTML page (the dashboard's index.html or viser's client), not an error body
    code="$("$venv/bin/python" -c "import sys, urllib.request as u; r = u.urlopen(sys.argv[1], timeout=5); \
print(r.status if b'<html' in r.read().lower() else 'no html')" "$url" 2>/dev/null || true)"
    [ "$code" = 200 ] && break
    sleep 1
  done
  [ "$code" = 200 ] || { cat "$log"; echo "plain install: $url did not answer 200 within 60 s" >&2; exit 1; }
  echo "plain install: $url -> 200 (HTML) $((SECONDS - started)) s after vgnav serve started"
done
