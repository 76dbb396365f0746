# The footms demo study: the procedural cohort of `footms demo` (4 control feet, 4 varus feet
# with known deformations), made on first use in out/demo. `make cohort` (default STUDY) runs it;
# `footms study configs/demo_study.yaml` runs it and writes the report.
name: demo
description: >-
  footms demo cohort: procedural feet (sizes from foot anthropometry), 4 controls vs 4 varus feet
  (calcaneal inversion with a raised arch or equinus).
subjects_dir: ../out/demo      # relative to this file
generate: demo                 # make the demo cohort there when it is missing
config: default.yaml           # the pipeline config (thesis defaults)
groups:
  reference: control
  compare: [varus]
statistics:
  test: mann-whitney-u
  alternative: two-sided
  alpha: 0.05
overrides:
  # the procedural calcaneus of an inverted (varus) foot misfits the Gait2392 template foot by up
  # to ~16 mm (attach's registration check, default 15 mm)
  attach: {max_registration_residual_mm: 30.0}
