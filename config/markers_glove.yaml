# Marker map of the glove in the real Qualisys recording (../shared/data, README there):
# mocap label -> marker link of config/urdf/hand_{right,left}.urdf.
# Palm: hand_top, hand_left, hand_right on the back of the hand (glove layout). The
# <finger>_middle markers sit on the proximal phalanges (thumb: its proximal phalanx); the
# solver fits them with the tip (~solver/bone_markers; false leaves them to the tools as an
# independent check of the reconstruction).
markers:
  hand_top: marker_hand_top
  hand_left: marker_hand_left
  hand_right: marker_hand_right
  thumb_tip: marker_thumb_tip
  index_tip: marker_index_tip
  middle_tip: marker_middle_tip
  ring_tip: marker_ring_tip
  little_tip: marker_little_tip
  thumb_middle: marker_thumb_middle
  index_middle: marker_index_middle
  middle_middle: marker_middle_middle
  ring_middle: marker_ring_middle
  little_middle: marker_little_middle
