# The footms gm26 study: the 26-bone Glasgow-Maastricht foot (seed 000) with its kinematic rhythms on
# the real feet of the shared data (../shared/data, never copied), each with all 26 bones: the real right
# and left foot of the opensim-models Gait2392 geometry (sub-R, sub-L) and the BodyParts3D right foot
# (sub-BP; "BodyParts3D, Copyright (c) The Database Center for Life Science licensed by CC
# Attribution-Share Alike 2.1 Japan").
# `nice -n 10 .venv/bin/footms study configs/gm26_study.yaml` makes the subject folders in out/gm26 on
# first use (footms.datasets.real_feet, as configs/real_feet_study.yaml), builds each gm26 foot
# (build-foot with build_foot.model gm26), attaches it to Gait2392 (attach: the 26 bones under the
# tibia, the foot muscles' points on their bones, the AFM markers on the bones and the tibia), exports
# it, computes moment arms, scales the leg to subject01's static trial (the 26 personal bones are not
# scaled) and runs IK of subject01's walking trial with the rhythms (<id>_constraints.yaml of attach:
# couplers, arch heights, inter-tarsal contact). The report's gm26 section gives the RoM relative to heel
# strike over stance (seed 000 Table 4 / Fig. 2).
#
# TRIALS: as configs/real_feet_study.yaml, subject01's trials for all three (NOT the feet's owners'
# motion; subject01's marker set has only heel, midfoot and toe markers on the foot, so most gm26 foot
# coordinates are driven by the rhythms and held near neutral: the multi-segment lab recording with
# the rhythms is benchmarks/gm26_lab.py). The demo cohort is not part of this study: its synthetic
# feet have 5 phalanges (one per toe), not the 14 the gm26 foot needs (build-foot names the missing
# ones).
name: gm26
description: >-
  The 26-bone gm26 foot with its kinematic rhythms (seed 000) built on the real right (sub-R) and left
  (sub-L) foot of the opensim-models geometry and the BodyParts3D right foot (sub-BP), attached to
  Gait2392; trials of the opensim-models subject01 (not the feet's owners' motion).
subjects_dir: ../out/gm26       # relative to this file (git-ignored)
generate: real-feet             # write/refresh sub-R, sub-L and sub-BP there from the shared data
shared_data: null               # null: $FOOTMS_SHARED_DATA, else ../shared/data next to the repository
config: default.yaml            # the pipeline config (thesis defaults)
subjects:
  - {id: sub-R, group: right}
  - {id: sub-L, group: left}
  - {id: sub-BP, group: bodyparts3d, overrides: {torsion: {source: bones}}}
groups:
  reference: right
  compare: [left, bodyparts3d]
stages: [build-foot, attach, torsion, export, moment-arms, scale, ik]
statistics:
  test: mann-whitney-u
  alternative: two-sided
  alpha: 0.05
overrides:
  build_foot:
    model: gm26                 # the 26-bone foot
    gm26_markers: afm           # AFM markers on the bones (and the tibia, attach.afm_markers)
  # subject01's marker names: "R" / "L" + the names below
  torsion:
    knee_markers: [.Knee.Lat, .Knee.Med]
    ankle_markers: [.Ankle.Lat, .Ankle.Med]
  scale:
    # the measurements of subject01_Setup_Scale.xml ({S} = the scanned side, {O} = the other side);
    # the personalized foot segments are not scaled
    scaler:
      time_range: [1.0, 2.0]
      measurements:
        pelvis: {marker_pairs: [[R.ASIS, L.ASIS]], bodies: {pelvis: XYZ}}
        thigh: {marker_pairs: [["{S}.ASIS", "{S}.Knee.Lat"], ["{O}.ASIS", "{O}.Knee.Lat"]],
                bodies: {"femur_{s}": XYZ, "femur_{o}": XYZ}}
        shank: {marker_pairs: [["{S}.Knee.Lat", "{S}.Ankle.Lat"], ["{O}.Knee.Lat", "{O}.Ankle.Lat"]],
                bodies: {"tibia_{s}": XYZ, "tibia_{o}": XYZ}}
        generic_foot: {marker_pairs: [["{O}.Heel", "{O}.Toe.Tip"]],
                       bodies: {"talus_{o}": XYZ, "calcn_{o}": XYZ, "toes_{o}": XYZ}}
        torso: {marker_pairs: [[V.Sacral, Top.Head]], bodies: {torso: XYZ}}
    placer:
      time_range: [1.0, 2.0]
  ik:
    time_range: [0.5, 2.5]      # subject01_Setup_IK.xml
  gait:
    trials: 1                   # subject01 has one walking trial
    heel_marker: .Heel
    toe_marker: .Toe.Tip
    sacrum_markers: [V.Sacral]
