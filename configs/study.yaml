# Example study config: every key a study may set (see footms/study/config.py, STUDY_SCHEMA).
# Paths are relative to this file. Run with `footms study configs/study.yaml` or, in parallel
# through make, `make cohort STUDY=configs/study.yaml -j4` then `make report STUDY=...`.
name: example
description: Varus feet of children with CP against control feet (van den Heuvel 2023 design).
subjects_dir: ../out/demo      # the folder of the sub-XX subject folders
generate: demo                 # (only for this example) make the demo cohort when it is missing
config: default.yaml           # pipeline config: thesis defaults for every stage

# Subjects: ids (folders in subjects_dir) or mappings; the group defaults to subject.yaml's.
subjects:
  - sub-01
  - sub-02
  - sub-03
  - sub-04
  - {id: sub-05, group: varus}
  - {id: sub-06, group: varus}
  - {id: sub-07, group: varus}
  # a subject-specific override: its own pipeline settings
  - {id: sub-08, group: varus, overrides: {build_foot: {png: false}}}

groups:
  reference: control           # compared against
  compare: [varus]             # null: every other group

# trials per kind (default: each subject.yaml's `trials`); per subject: subjects[i].trials
trials: {}

stages: [build-foot, attach, torsion, axes, export, moment-arms, scale, ik, pgrf, id, so]   # null: the config's
until: null                    # last stage to run

# pipeline settings for every subject of this study (over config)
overrides:
  moment_arms: {points: 50}
  gait: {trials: 3}            # three walking trials per subject averaged (thesis 2.5.3)

statistics:
  test: mann-whitney-u
  alternative: two-sided
  alpha: 0.05
  method: exact

report:
  out: null                    # default: <subjects_dir>/derivatives/footms/example/report.html
  figures: true
  title: null
