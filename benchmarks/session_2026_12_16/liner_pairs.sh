#!/bin/bash
# Paired, interleaved: the 5 mm bench deck at k = 1.5, 1 s, with and without the liner stress tracking (h15), by hand, 1 process.
OUT=/tmp/h11/ls; N=${1:-3}
echo "uptime start: $(uptime)" > $OUT/results.txt
for i in $(seq 1 $N); do
  if [ $(( i % 2 )) -eq 1 ]; then order="stress plain"; else order="plain stress"; fi
  for v in $order; do
    rm -rf $OUT/$v$i; cp -r $OUT/$v $OUT/$v$i
    (cd $OUT/$v$i && /usr/bin/time -f "$v $i %U %S %e" -a -o $OUT/results.txt nice -n 5 liggghts -in in.transfer > screen.log 2>&1)
  done
done
echo "uptime end: $(uptime)" >> $OUT/results.txt
