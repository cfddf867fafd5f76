#!/usr/bin/env bash
# Rebuilds the real-airspace suite from X-Plane's awy.dat (version 640, data
# cycle 2013.10, as shipped by the PyPI package bluesky-navdata 1.0.0):
#   python3 -m venv /tmp/nav && /tmp/nav/bin/pip install bluesky-navdata==1.0.0
#   scenarios/data/real/build.sh /tmp/nav/lib/python3.11/site-packages/bluesky/resources/navdata/awy.dat
# The airways of each sector were picked from `import-airways --box` listings
# (longest chains first, some preferring airways that share fixes); a
# `:reverse` is where the default west-to-east direction would oppose an
# airway it shares a stretch with.
set -euo pipefail
awy=${1:?usage: build.sh AWY_FILE}
here=$(cd "$(dirname "$0")" && pwd)
sector() {
  local name=$1 box=$2 airways=$3
  cargo xtask scenario import-airways "$awy" --box "$box" --airways "$airways" --name "$name" --out "$here/$name.toml"
}
sector benelux 50,53,3,7 UN872,UN873,TB6,UZ703,UL608,TG1,UZ709:reverse
sector cn-east 30,33,117,122 A470,R343,A593,A599,G330,W17
sector de-south-shared 48,51,7,12 UL603,UL610,UL984,UM726,Y102,Y103
sector de-south 48,51,7,12 UL603,TL8,UL610,TB6,TB1,UN869,UL984
sector es-central 39,42,-5,0 UN733,UN975,UN857,UN864,UN871,UN10
sector fr-paris 47,50,0,4 UL612,UN858,UN859,UN857,UN872,UM733,UN873
sector it-north 43.5,46.5,7.5,12 UM985,UM872,UL153,UM984,UM730,UL612,UL995
sector jp-central 33.5,36.5,135,140 V17,G597,V55,V59,V28,V52
sector uk-midlands 51,54,-3,1 UN57,UN601,UL10,UP155,UY70,UL26,UL613
sector us-florida 27,30.5,-84,-80 J20,J113,J53,J81,J45,J79
sector us-midwest-shared 39,42,-97,-92 J18,J151,J45,J64,J25,J233
sector us-midwest 39,42,-97,-92 J18,J192,J96,J151,J24,J64,J80
sector us-northeast 39.5,42.5,-78,-73 J80,J6,J77,J70,J95,J75,J146
sector us-southwest 33,36.5,-116,-111 J92,J11,J134,J96,J86,J72,J110
sector us-texas 31,34,-99,-95 J131,J66,J58,J50,J87,J25,J33
