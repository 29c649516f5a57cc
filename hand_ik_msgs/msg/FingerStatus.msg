# What the solver did for one finger in one frame.

uint8 CONVERGED=0       # every seen marker of the finger within its tolerance of the published pose
uint8 UNREACHABLE=1     # tip marker beyond the finger's reach: finger stretched towards it
uint8 MAX_ITERATIONS=2  # iteration limit reached before tolerance
uint8 STALLED=3         # tip stopped moving between iterations before tolerance
uint8 PREDICTED=4       # no marker of the finger usable: predicted by the motion model
uint8 INVALID=5         # input unusable (e.g. palm lost): finger held
uint8 TIME_BUDGET=6     # the solver's time budget ran out before tolerance
uint8 BLENDING=7        # (no longer produced) the finger gliding from a prediction to its solution
uint8 CONSTRAINED=8     # a seen marker off its tolerance because a constraint (joint limits,
                        # transdigital limits, self-collision) holds the finger back
uint8 LAGGING=9         # a seen marker off its tolerance, the motion prior holding the finger
                        # back (a move faster than the prior expects)

# thumb, index, middle, ring or little
string name
uint8 status
# FABRIK iterations plus Gauss-Newton steps used this frame (0 when predicted or held).
uint16 iterations
# Distance from the published fingertip skin point to its marker, metres. Negative when
# the marker was not available this frame.
float32 residual
