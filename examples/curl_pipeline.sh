#!/usr/bin/env bash
# Bakes a scene through a running `hemibake serve` with nothing but curl: submit, poll, download.
#
#   examples/curl_pipeline.sh IN.glb OUT.glb ['resolution=512&element_size=0.02']
#
# The server is $HEMIBAKE_URL (default http://127.0.0.1:8080). A .gltf input (data: URIs
# only) is sent as model/gltf+json, anything else as model/gltf-binary. Exits non-zero with
# the server's problem document when the job is refused, fails or is cancelled.
set -euo pipefail

if [[ $# -lt 2 ]]; then
  echo "usage: $0 IN.(glb|gltf) OUT [query]" >&2
  exit 2
fi
in=$1 out=$2 query=${3:-}
url=${HEMIBAKE_URL:-http://127.0.0.1:8080}
case "$in" in
  *.gltf) type=model/gltf+json ;;
  *) type=model/gltf-binary ;;
esac

# A JSON string member of a flat-enough document, without jq.
field() { sed -n "s/.*\"$1\":\"\\([^\"]*\\)\".*/\\1/p" <<<"$2"; }
number() { sed -n "s/.*\"$1\":\\([0-9.eE+-]*\\).*/\\1/p" <<<"$2"; }

accepted=$(curl -sS --fail-with-body -H "Content-Type: $type" --data-binary "@$in" \
  "$url/v1/jobs?$query") || { echo "refused: $accepted" >&2; exit 1; }
id=$(field id "$accepted")
echo "job $id accepted" >&2

while :; do
  job=$(curl -sS --fail-with-body "$url/v1/jobs/$id")
  # The status member is the last "status" before "stats"; progress is printed as it goes.
  state=$(sed -n 's/.*"status":"\([a-z]*\)".*/\1/p' <<<"$job")
  case "$state" in
    succeeded) break ;;
    queued | running)
      printf '\r%s: %s shots, unshot %s   ' "$state" "$(number shots "$job")" \
        "$(number unshot_fraction "$job")" >&2
      sleep 0.5 ;;
    *)
      echo >&2
      echo "job $id $state: $job" >&2
      exit 1 ;;
  esac
done
echo >&2
curl -sS --fail-with-body -o "$out" "$url/v1/jobs/$id/result"
echo "job $id: $(number shots "$job") shots, stop $(field stop "$job") -> $out" >&2
