# Marginals of the belief over the perceptual classes (location x identity).
std_msgs/Header header
uint32 tap                    # the belief after this many taps of the run (a prior: before them)
float64[] locations           # class locations, m
float64[] identities          # class identities (edge angles), rad
float64[] location_marginal   # sums to 1
float64[] identity_marginal   # sums to 1
