# What the solver did for one finger in one frame.

uint8 CONVERGED=0       # FABRIK met the tip marker within tolerance
uint8 UNREACHABLE=1     # tip marker beyond the finger's reach: finger stretched towards it
uint8 MAX_ITERATIONS=2  # iteration limit reached before tolerance
uint8 STALLED=3         # tip stopped moving between iterations before tolerance
uint8 PREDICTED=4       # tip marker missing or rejected: pose carried over from the last frame
uint8 INVALID=5         # input unusable (e.g. palm lost): finger held
uint8 TIME_BUDGET=6     # the solver's time budget ran out before tolerance
uint8 BLENDING=7        # not published: a finger gliding back from a prediction is
                        # CONVERGED with its tip on its marker, else LAGGING
uint8 CONSTRAINED=8     # solved, but a constraint (joint limits, limits between fingers,
                        # self-collision, the intradigital coupling's reach) holds the
                        # published tip off its marker (residual)
uint8 LAGGING=9         # solved, but the joint-speed limit, the flexion filter's motion
                        # model (or the glide back from a prediction) holds the published
                        # finger back: its tip is off its marker (residual) until it catches up
uint8 MISFIT=10         # solved with its bone markers (the glove's *_middle), but a marker
                        # is further from the model than ~solver/converged_residual plus
                        # 3 sigma of its noise: a misplaced marker or a wrong subject model

# thumb, index, middle, ring or little
string name
uint8 status
# FABRIK iterations used this frame (0 when predicted or held).
uint16 iterations
# Distance from the solved fingertip to its marker, metres. Negative when the
# marker was not available this frame.
float32 residual
