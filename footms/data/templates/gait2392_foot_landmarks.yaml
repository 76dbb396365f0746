# Template landmark set for registering Gait2392's foot muscle path points onto a personal foot.
#
# The 14 landmarks of thesis Table 2.2 (footms.foot.landmarks.LANDMARKS) on the real right foot
# of the public opensim-models collection (Geometry/*_rv.vtp, *_rvs.vtp; Gait2392 by Delp S.L.,
# Loan J.P., Hoy M.G., Zajac F.E., Topp E.L., Rosen J.M., Thelen D.G., Anderson F.C., Seth A.;
# CC BY 3.0), whose bone meshes are drawn in Gait2392's talus, calcn and toes frames.
# Picked by the fixed geometric rules of tests/data/make_real_foot_landmarks.py (values equal to
# tests/data/real_foot_right_landmarks.yaml, checked by tests/test_attach.py).
#
# Frame: Gait2392 calcn_r at the default pose (ankle, subtalar and MTP angles 0), metres; the
# talus mesh is moved by minus the subtalar offset and the phalanges by the MTP offset. The left
# template is this one with z negated (Gait2392's left foot is the mirror image of its right).
frame: calcn_r
side: right
units: m
source: opensim-models Geometry real right foot, rules of tests/data/make_real_foot_landmarks.py
landmarks:
  tc_medial: [0.058475, 0.040879, -0.019353]
  tc_lateral: [0.050362, 0.032796, 0.00897]
  talar_neck_superior: [0.063696, 0.049859, -0.011498]
  calcaneus_posterolateral_inferior: [0.002803, 0.001005, 0.001234]
  sustentaculum_tali_superior: [0.049317, 0.036572, -0.023776]
  talonavicular_medial: [0.078461, 0.032553, -0.021978]
  calcaneocuboid_lateral: [0.069742, 0.014943, 0.016796]
  calcaneus_lateral_process: [0.014779, -0.000221, 0.007871]
  mt1_cuneiform_medial: [0.121248, 0.020721, -0.031216]
  mt5_tuberosity_lateral: [0.076295, 0.014315, 0.038331]
  navicular_tuberosity: [0.081281, 0.021932, -0.036706]
  mt3_base_superior: [0.103744, 0.029365, 0.007196]
  mt1_head_medial: [0.179599, 0.003327, -0.032642]
  mt5_head_lateral: [0.138366, 0.000257, 0.043940]
