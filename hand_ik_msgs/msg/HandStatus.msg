# Per-frame status of the hand_ik solver, published on ~status.

uint8 OK=0         # palm and every finger solved from markers
uint8 PREDICTED=1  # palm solved, one or more fingers predicted
uint8 HOLD=2       # fewer than two usable palm markers: whole hand held at its last pose
uint8 RESET=3      # tracker reset this frame (time jump, frame_id change, first frame)
uint8 INVALID=4    # nothing could be solved and there is no previous pose to hold

# stamp and frame_id copied from the input MarkerArray.
std_msgs/Header header
uint64 frame_number
uint8 status

# Wall time the tracker spent on this frame, seconds.
float32 solve_time

# Labels of markers the model needs that were absent, occluded or non-finite.
string[] missing_markers
# Labels of markers rejected as outliers (jump larger than physically possible).
string[] rejected_markers

# One entry per finger, in the order thumb, index, middle, ring, little.
hand_ik_msgs/FingerStatus[] fingers

# Labelling: which input point is which marker (unlabelled input: sensor_msgs/PointCloud,
# PointCloud2, MarkerArray entries with an empty label; or ~input/relabel on labelled input).
uint8 LABELS_AS_GIVEN=0  # labelled input taken as it is (no labelling this frame)
uint8 LABELS_TRACKED=1   # labelled from the last frame's track
uint8 LABELS_ACQUIRED=2  # no track: the hand was found (acquired) this frame
uint8 LABELS_LOST=3      # no track and no hand found: nothing labelled
uint8 labelling
# Points read (finite, inside ~input/workspace), markers given a point, points given none
# (body markers, other subjects, ghosts). Zero with LABELS_AS_GIVEN.
uint32 points
uint32 assigned_markers
uint32 left_out_points
# Labels of the markers that got a point again after a frame without one (or at
# acquisition), and of those whose point carried another label, or none (repaired swaps).
string[] reacquired_markers
string[] repaired_markers
