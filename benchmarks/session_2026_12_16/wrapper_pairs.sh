#!/bin/bash
# Interleaved triplets on the smoke case: chute dem run --no-analyse from main (before), from this branch (after),
# and liggghts by hand on the same rendered deck; CPU (user, sys) and wall of each, order rotated per repeat.
cd /work/wt/h11
N=${1:-5}; OUT=${2:-/tmp/h11/wp}
rm -rf $OUT; mkdir -p $OUT
.venv/bin/chute -q dem render cases/smoke_hood.yaml --out $OUT/deck >/dev/null
echo "uptime start: $(uptime)" > $OUT/results.txt
run() {
  case $1 in
    main) PYTHONPATH=/tmp/h11/mainsrc /usr/bin/time -f "main $2 %U %S %e" -a -o $OUT/results.txt nice -n 5 .venv/bin/python -m chutecli -q dem run cases/smoke_hood.yaml --out $OUT/m$2 --no-analyse >/dev/null 2>&1 ;;
    branch) PYTHONPATH=/tmp/h11/branchsrc /usr/bin/time -f "branch $2 %U %S %e" -a -o $OUT/results.txt nice -n 5 .venv/bin/python -m chutecli -q dem run cases/smoke_hood.yaml --out $OUT/b$2 --no-analyse >/dev/null 2>&1 ;;
    hand) cp -r $OUT/deck $OUT/h$2; (cd $OUT/h$2 && /usr/bin/time -f "hand $2 %U %S %e" -a -o $OUT/results.txt nice -n 5 liggghts -in in.transfer > screen.log 2>&1) ;;
  esac
}
for i in $(seq 1 $N); do
  case $(( i % 3 )) in
    1) order="main branch hand";; 2) order="branch hand main";; 0) order="hand main branch";;
  esac
  for who in $order; do run $who $i; done
done
echo "uptime end: $(uptime)" >> $OUT/results.txt
