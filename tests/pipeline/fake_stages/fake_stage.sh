#!/bin/bash
# A stand-in for a ProstaSim stage in the driver's tests. Reads its inputs, writes each output
# (content = stage name, parameters and the hashes of its inputs, so equal inputs give equal
# outputs) through a temporary file and a rename, like a real stage.
#   fake_stage.sh --name N [--in F]... [--out F]... [--out-dir D]... [--param K=V]...
#                 [--wait-for F] [--touch F]
# Environment, so a test can change behaviour without changing the stage's declaration:
#   FAKE_FAIL=a,b      these stages write half an output, then exit 3
#   FAKE_HANG=a        this stage writes half an output in place (non-atomic), touches
#                      FAKE_HANG_READY, then sleeps (to be killed mid-write)
#   FAKE_SLOW=a        this stage sleeps 1.5 s before writing
#   FAKE_WAIT_S=10     how long --wait-for waits
set -u
name="" ins=() outs=() dirs=() params=() wait_for="" touch_file=""
while [ $# -gt 0 ]; do
  case "$1" in
    --name) name=$2; shift 2;;
    --in) ins+=("$2"); shift 2;;
    --out) outs+=("$2"); shift 2;;
    --out-dir) dirs+=("$2"); shift 2;;
    --param) params+=("$2"); shift 2;;
    --wait-for) wait_for=$2; shift 2;;
    --touch) touch_file=$2; shift 2;;
    *) echo "fake_stage: unknown option $1" >&2; exit 2;;
  esac
done
echo "$name" >> runs.log
echo "[$name] 1. Read ${#ins[@]} inputs"
echo "fake $name says hello on stderr" >&2
echo "[$name] BLAS threads: OPENBLAS_NUM_THREADS=${OPENBLAS_NUM_THREADS-unset}"
content="stage $name"$'\n'
for p in "${params[@]+"${params[@]}"}"; do content+="param $p"$'\n'; done
for f in "${ins[@]+"${ins[@]}"}"; do
  if [ -d "$f" ]; then h=$(cd "$f" && find . -type f ! -name '.*' | sort | xargs cat | sha256sum)
  elif [ -f "$f" ]; then h=$(sha256sum < "$f")
  else echo "fake_stage $name: input $f missing" >&2; exit 3; fi
  content+="input $f ${h%% *}"$'\n'
done
if [ -n "$touch_file" ]; then touch "$touch_file"; fi
if [ -n "$wait_for" ]; then
  for _ in $(seq $(( ${FAKE_WAIT_S:-10} * 10 ))); do [ -e "$wait_for" ] && break; sleep 0.1; done
  if [ ! -e "$wait_for" ]; then echo "fake_stage $name: $wait_for never appeared" >&2; exit 1; fi
fi
in_list() { [[ ",${2:-}," == *",$1,"* ]]; }
if in_list "$name" "${FAKE_SLOW:-}"; then sleep 1.5; fi
if in_list "$name" "${FAKE_FAIL:-}"; then
  for o in "${outs[@]+"${outs[@]}"}"; do printf 'half of' > ".$(basename "$o").tmp.$$"; done
  echo "fake_stage $name: failing as asked" >&2; exit 3
fi
if in_list "$name" "${FAKE_HANG:-}"; then
  for o in "${outs[@]+"${outs[@]}"}"; do printf 'half of %s' "$name" > "$o"; done
  echo $$ > .hang.ready.tmp && mv .hang.ready.tmp "${FAKE_HANG_READY:-hang.ready}"
  sleep 30; exit 0
fi
write() {  # temp file beside the target, then rename: readers never see half a file
  local target=$1 text=$2 tmp
  tmp="$(dirname "$target")/.$(basename "$target").tmp.$$"
  printf '%s' "$text" > "$tmp" && mv -f "$tmp" "$target"
}
for o in "${outs[@]+"${outs[@]}"}"; do write "$o" "$content"; done
for d in "${dirs[@]+"${dirs[@]}"}"; do
  mkdir -p "$d"; write "$d/a.txt" "$content a"; write "$d/b.txt" "$content b"
done
echo "[$name] 2. Wrote ${#outs[@]} outputs"
