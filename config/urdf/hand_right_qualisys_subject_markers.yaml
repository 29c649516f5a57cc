# Subject marker map written by hand_ik::hand::calibrate.
# scale 1.0027, finger bone scales 0.9981 1.1430 1.0616 1.1248 1.2618 (thumb..little), 3000 palm frames.
# palm offset not fitted (nominal layout), finger roll 0.0000 0.2775 0.4628 0.5624 0.6558, abduction offset 0.0000 0.0000 0.0000 0.0000 0.0000, flexion offset 0.0000 0.0000 0.0000 0.0000 0.0000 rad (thumb..little).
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
