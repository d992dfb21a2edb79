#!/usr/bin/env bash
# How docs/evidence/quarter_budget/ was made: configs/evidence_half_cheetah.toml (seed 2, 250 epochs per agent
# stage) on 2 cores, two stages at a time with --only, then the report copied here.
# Run from the repository root after `cargo build --release --bins`.
set -euo pipefail
L=target/release/launcher
C=configs/evidence_half_cheetah.toml
D=runs/evidence
$L pipeline $C --run-dir $D --only diayn
( $L pipeline $C --run-dir $D --only retrain,distilled,finetune_retrain,herf_retrain,herf_random > $D/a.log 2>&1 ) &
( $L pipeline $C --run-dir $D --only distill,profile,curriculum,finetune_random,finetune_diayn,herf_diayn,finetune_curriculum,herf_curriculum > $D/b.log 2>&1 ) &
wait
$L report $C --run-dir $D
