cd /work/main
L=target/release/launcher
( $L run runs/evidence/seed2/curriculum/config.toml --inline --run-dir runs/evidence_ext/curriculum3 --set 'curriculum.discriminators=["runs/evidence/seed2/distill/student_w20.ckpt","runs/evidence/seed2/distill/student_w300.ckpt","runs/evidence/seed2/diayn/checkpoint.ckpt"]' --set 'curriculum.switch_epochs=[85,170]' > runs/evidence_ext/curriculum3.log 2>&1; echo "exit $?" >> runs/evidence_ext/curriculum3.log ) &
( $L run runs/evidence/seed2/distill/config.toml --inline --run-dir runs/evidence_ext/distill_soft --set distill.labels=soft > runs/evidence_ext/distill_soft.log 2>&1 && $L run runs/evidence/seed2/curriculum/config.toml --inline --run-dir runs/evidence_ext/curriculum_soft --set 'curriculum.discriminators=["runs/evidence_ext/distill_soft/student_w20.ckpt","runs/evidence/seed2/diayn/checkpoint.ckpt"]' > runs/evidence_ext/curriculum_soft.log 2>&1; echo "exit $?" >> runs/evidence_ext/curriculum_soft.log ) &
wait
