#!/bin/bash
# Image means (± standard error) of the splitting modes, old binary vs new, same seed.
# usage: OLD=path/to/old/roulette NEW=target/release/roulette bench/split_streams.sh
OLD=${OLD:?set OLD to the binary to compare against}; NEW=${NEW:-target/release/roulette}
for case in "cornell-box --termination split:2+rr:albedo" "dark-room --termination split:2+rr:albedo" "white-room --termination split:2+rr:albedo" "furnace --termination split:2+rr:albedo" "glass --termination split:2+rr:albedo" "glass --dielectric split:3" "glass --termination split:3.5+rr:albedo,start=1 --dielectric split:8"; do
  set -- $case; s=$1; shift
  for b in "$OLD" "$NEW"; do
    m=$($b render builtin:$s -D res=32 --spp 512 --quiet -o /tmp/x.exr "$@" 2>&1 | grep "image mean" | sed 's/.*RGB): //')
    echo "$s $* | $b | $m"
  done
done
