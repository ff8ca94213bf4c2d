#!/usr/bin/env bash
# Mutation testing of the safety code: cargo mutants on the files in
# mutants/safety-files.txt, each mutant tested by the tests of the crate that holds it
# (not the whole workspace). Every missed mutant must be listed in
# mutants/equivalent.txt with a reason.
#
#   scripts/mutants.sh                 every safety file
#   scripts/mutants.sh --in-diff REV   only mutants in lines changed since REV (git diff REV)
#   scripts/mutants.sh FILE...         these files (of the list)
#
# Output in target/mutants/ (cargo mutants' mutants.out). Exit 0 when nothing but the
# listed equivalents was missed, 1 otherwise (the unlisted ones printed), 2 bad usage.
# Installs cargo-mutants (crates.io) when it is not there. EHB_MUTANTS_JOBS=N runs N
# mutants at once (cargo mutants -j).
set -euo pipefail
cd "$(dirname "$0")/.."
die() { echo "mutants.sh: $*" >&2; exit 2; }
DIFF_BASE=""
FILES=()
while [ $# -gt 0 ]; do
  case $1 in
    --in-diff) [ $# -ge 2 ] || die "--in-diff needs a git revision"; DIFF_BASE=$2; shift 2 ;;
    -h|--help) sed -n '2,14p' "$0"; exit 0 ;;
    -*) die "unknown option $1 (see --help)" ;;
    *) grep -qx "$1" mutants/safety-files.txt || die "$1 is not in mutants/safety-files.txt"; FILES+=("$1"); shift ;;
  esac
done
[ ${#FILES[@]} -gt 0 ] || mapfile -t FILES < <(grep -v '^\s*#' mutants/safety-files.txt | grep -v '^\s*$')
if ! cargo mutants --version >/dev/null 2>&1; then
  echo "mutants.sh: installing cargo-mutants" >&2
  cargo install --locked cargo-mutants >&2
fi
# Every listed equivalent must still be a mutant of its file, as cargo mutants names it: a
# change that moves its line must move its entry (or the entry would hide nothing and a
# full run would report the moved mutant).
listed=$(grep -v '^\s*#' mutants/equivalent.txt | sed -E 's/\s+#.*$//' | grep -v '^\s*$' || true)
if [ -n "$listed" ]; then
  LARGS=()
  while read -r f; do LARGS+=(-f "$f"); done < <(printf '%s\n' "$listed" | cut -d: -f1 | sort -u)
  known=$(cargo mutants --list "${LARGS[@]}" 2>/dev/null) || { echo "mutants.sh: cargo mutants --list failed" >&2; exit 1; }
  stale=$(printf '%s\n' "$listed" | grep -vxF -f <(printf '%s\n' "$known") || true)
  if [ -n "$stale" ]; then
    echo "mutants.sh: listed in mutants/equivalent.txt but not a mutant of the code (its line moved?):"
    printf '  %s\n' "$stale"
    exit 1
  fi
fi
ARGS=()
for f in "${FILES[@]}"; do ARGS+=(-f "$f"); done
OUT=target/mutants
mkdir -p "$OUT"
if [ -n "$DIFF_BASE" ] && ! git cat-file -e "$DIFF_BASE^{commit}" 2>/dev/null; then
  echo "mutants.sh: $DIFF_BASE is not a commit of this clone (shallow?): testing every safety file" >&2
  DIFF_BASE=""
fi
if [ -n "$DIFF_BASE" ]; then
  git diff "$DIFF_BASE" -- "${FILES[@]}" > "$OUT/changes.diff"
  if [ ! -s "$OUT/changes.diff" ]; then
    echo "mutants.sh: no safety file changed since $DIFF_BASE: nothing to test"
    exit 0
  fi
  ARGS+=(--in-diff "$OUT/changes.diff")
fi
start=$(date +%s)
set +e
cargo mutants --no-shuffle --test-workspace=false ${EHB_MUTANTS_JOBS:+-j "$EHB_MUTANTS_JOBS"} "${ARGS[@]}" -o "$OUT" > "$OUT/log.txt" 2>&1
rc=$?
set -e
secs=$(( $(date +%s) - start ))
R="$OUT/mutants.out"
if [ $rc -ne 0 ] && [ $rc -ne 2 ] && [ $rc -ne 3 ]; then
  # 2: some missed, 3: some timed out; anything else is cargo mutants failing to run.
  tail -20 "$OUT/log.txt" >&2
  echo "mutants.sh: cargo mutants failed (status $rc); log: $OUT/log.txt" >&2
  exit 1
fi
count() { local n; n=$(grep -c . "$R/$1.txt" 2>/dev/null) || true; echo "${n:-0}"; }
# The listed equivalents, as cargo mutants names them (FILE:LINE:COL: MUTATION).
listed=$(grep -v '^\s*#' mutants/equivalent.txt | sed -E 's/\s+#.*$//' | grep -v '^\s*$' || true)
unlisted=$( { cat "$R/missed.txt" "$R/timeout.txt" 2>/dev/null || true; } | grep -vxF -f <(printf '%s\n' "$listed") || true)
missed=$(count missed); equivalent=$(( missed + $(count timeout) - $(printf '%s' "$unlisted" | grep -c . || true) ))
echo "mutants.sh: $(count caught) caught, $missed missed ($equivalent listed as equivalent), $(count timeout) timed out, $(count unviable) unviable, in ${secs} s (${#FILES[@]} files${DIFF_BASE:+, changed since $DIFF_BASE})"
if [ -n "$unlisted" ]; then
  echo "mutants.sh: not caught and not listed in mutants/equivalent.txt:"
  printf '  %s\n' "$unlisted"
  exit 1
fi
